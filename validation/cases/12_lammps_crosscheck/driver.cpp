// Case 12: the shared steady-shear case against Debian's LAMMPS from the same initial state
// (README.md): effective friction, coordination number and breakage rate over the window.
#include "validation/cases/drivers.hpp"
#include "validation/cases/support.hpp"

#include "common/hdf5.hpp"
#include "dem/run/ensemble.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iomanip>
#include <set>
#include <sstream>
#include <tuple>

namespace enduring::validation {

namespace {

/// Per block of the window [t0, t1]: sums of sigma_xz, p, Z and sample counts; breaks.
struct Blocks {
  std::vector<std::vector<double>> b; ///< per block: {sum sxz, sum p, sum Z, n, breaks}
  Blocks(int n) : b(std::size_t(n), std::vector<double>(5, 0.0)) {}
  int of(double t, double t0, double t1) const {
    if (t <= t0 || t > t1 + 1e-9)
      return -1;
    return std::min(int(b.size()) - 1, int((t - t0) / (t1 - t0) * double(b.size())));
  }
};

struct Comparison {
  Measurement mu, z;
};

Comparison summarise(const Blocks& bl) {
  Comparison c;
  c.mu = jackknife(bl.b, [](const std::vector<double>& s) { return s[0] / s[1]; });
  c.z = jackknife(bl.b, [](const std::vector<double>& s) { return s[2] / s[3]; });
  return c;
}

bool have_lammps(std::string* exe) {
  const char* e = std::getenv("ENDURING_LAMMPS");
  *exe = e ? e : "lmp";
  return std::system(("command -v '" + *exe + "' > /dev/null 2>&1").c_str()) == 0;
}

} // namespace

bool lammps_available() {
  std::string exe;
  return have_lammps(&exe);
}

CaseOutput run_lammps_crosscheck(const CaseContext& ctx) {
  std::string lmp;
  if (!have_lammps(&lmp))
    throw std::runtime_error("LAMMPS (`lmp`) not found");
  const bool quick = ctx.tier == Tier::quick;
  const SteadyEnsemble ens = steady_ensemble(ctx, true, false);
  const std::string ours = quick ? ens.linear : dem::replica_file(ens.linear, 0);
  const h5::File f = h5::File::open_read(ours);
  const auto consts = f.open_group("constants");
  const double dt = consts.attr_double("dt");
  const auto box = consts.attr_vector("box_length");
  const auto st = f.open_group("age_statistics");
  const double t0 = st.attr_double("window_start"), t1 = st.attr_double("window_end");
  const int nblocks = int(st.attr_int("blocks"));
  const double rate = st.attr_double("shear_rate");

  // The initial state as a LAMMPS data file: untilted box (strain 0), lab velocities.
  const auto snap = f.open_group("snapshots/0000");
  h5::Shape shape;
  const auto x = snap.read<double>("position", &shape);
  const auto v = snap.read<double>("velocity");
  const auto w = snap.read<double>("spin");
  const auto rad = snap.read<double>("radius");
  const auto mass = snap.read<double>("mass");
  const std::size_t n = rad.size();
  const std::string data = (ctx.work_dir / "initial.data").string();
  {
    std::ofstream o(data);
    o << std::setprecision(17) << "enduring t = 0 state of " << ours << "\n\n"
      << n << " atoms\n1 atom types\n\n"
      << -0.5 * box[0] << ' ' << 0.5 * box[0] << " xlo xhi\n"
      << -0.5 * box[1] << ' ' << 0.5 * box[1] << " ylo yhi\n"
      << -0.5 * box[2] << ' ' << 0.5 * box[2] << " zlo zhi\n0 0 0 xy xz yz\n\nAtoms # sphere\n\n";
    for (std::size_t i = 0; i < n; ++i)
      o << i + 1 << " 1 " << 2 * rad[i] << ' ' << mass[i] / (4.0 / 3.0 * M_PI * std::pow(rad[i], 3))
        << ' ' << x[3 * i] << ' ' << x[3 * i + 1] << ' ' << x[3 * i + 2] << '\n';
    o << "\nVelocities\n\n";
    for (std::size_t i = 0; i < n; ++i)
      o << i + 1 << ' ' << v[3 * i] + rate * x[3 * i + 2] << ' ' << v[3 * i + 1] << ' '
        << v[3 * i + 2] << ' ' << w[3 * i] << ' ' << w[3 * i + 1] << ' ' << w[3 * i + 2] << '\n';
  }
  const auto t = f.read<double>("series/time");
  const long steps = std::lround(t.back() / dt);
  const long every = std::max(1L, std::lround(0.01 / dt));
  const std::string series = (ctx.work_dir / "lammps_series.txt").string();
  const std::string breaks = (ctx.work_dir / "lammps_breaks.txt").string();
  const std::string log = (ctx.work_dir / "lammps.log").string();
  std::ostringstream cmd;
  cmd << std::setprecision(17) << "OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 "
      << ENDURING_MPIEXEC_CMD << " -n 2 " << lmp << " -in '"
      << (ctx.case_dir / "lammps.in").string() << "' -log '" << log << "' -screen none -var data '"
      << data << "' -var dt " << dt << " -var rate " << rate << " -var steps " << steps
      << " -var every " << every << " -var series '" << series << "' -var breaks '" << breaks
      << "' > '" << (ctx.work_dir / "lammps.out").string() << "' 2>&1";
  const auto start = std::chrono::steady_clock::now();
  if (std::system(cmd.str().c_str()) != 0)
    throw std::runtime_error("LAMMPS failed: see " + log);
  const double lammps_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

  // enduring: contact stress (the part LAMMPS's `compute pressure NULL pair` reports),
  // coordination, breaks per interval.
  Blocks a(nblocks), b(nblocks);
  {
    const auto contact = f.read<double>("stress/contact");
    const auto z = f.read<double>("series/coordination");
    const auto br = f.read<double>("series/breakage_rate");
    for (std::size_t i = 1; i < t.size(); ++i) {
      const int k = a.of(t[i], t0, t1);
      if (k < 0)
        continue;
      const double* s = &contact[9 * i];
      a.b[k][0] += 0.5 * (s[2] + s[6]);
      a.b[k][1] += -(s[0] + s[4] + s[8]) / 3.0;
      a.b[k][2] += z[i];
      a.b[k][3] += 1;
      a.b[k][4] += br[i] * double(n) / 2.0 * (t[i] - t[i - 1]); // events in the interval
    }
  }
  {
    std::ifstream in(series);
    std::string line;
    while (std::getline(in, line)) {
      if (line.empty() || line[0] == '#')
        continue;
      std::istringstream ls(line);
      double step, pxz, p, z;
      if (!(ls >> step >> pxz >> p >> z))
        continue;
      const int k = b.of(step * dt, t0, t1);
      if (k < 0)
        continue;
      b.b[k][0] += -pxz;
      b.b[k][1] += p;
      b.b[k][2] += z;
      b.b[k][3] += 1;
    }
    std::ifstream bin(breaks);
    bool rows = false;
    std::set<std::tuple<double, double, double>> seen;
    while (std::getline(bin, line)) {
      if (line.rfind("ITEM:", 0) == 0) {
        rows = line.rfind("ITEM: ENTRIES", 0) == 0;
        continue;
      }
      if (!rows)
        continue;
      std::istringstream ls(line);
      double id1, id2, created, broken;
      if (ls >> id1 >> id2 >> created >> broken) {
        // Each break once: a pair on a rank boundary is reported by both ranks.
        const auto key = std::make_tuple(std::min(id1, id2), std::max(id1, id2), created);
        if (!seen.insert(key).second)
          continue;
        const int k = b.of(broken, t0, t1);
        if (k >= 0)
          b.b[k][4] += 1;
      }
    }
  }
  auto rate_of = [&](const Blocks& bl) {
    return jackknife(bl.b, [&](const std::vector<double>& s) {
      // breaks / (N/2 x time of the kept blocks); each block spans (t1 - t0)/B.
      double all = 0;
      for (const auto& blk : bl.b)
        all += blk[3];
      return 2.0 * s[4] / (double(n) * (t1 - t0) * s[3] / all);
    });
  };
  const Comparison ca = summarise(a), cb = summarise(b);
  const Measurement ra = rate_of(a), rb = rate_of(b);
  CaseOutput o;
  o.notes = ens.notes;
  auto diff = [](const Measurement& p, const Measurement& q) {
    return Measurement{p.value - q.value, std::hypot(p.error, q.error)};
  };
  o.values["mu_eff_enduring"] = ca.mu;
  o.values["mu_eff_lammps"] = cb.mu;
  o.values["mu_eff_difference"] = diff(ca.mu, cb.mu);
  o.values["coordination_enduring"] = ca.z;
  o.values["coordination_lammps"] = cb.z;
  o.values["coordination_difference"] = diff(ca.z, cb.z);
  o.values["breakage_rate_enduring"] = ra;
  o.values["breakage_rate_lammps"] = rb;
  o.values["breakage_rate_difference"] = diff(ra, rb);
  o.values["lammps_seconds"] = {lammps_seconds, 0};
  std::ofstream(ctx.work_dir / "runs.txt")
      << "enduring " << ours << "\nlammps " << series << "\nwindow " << t0 << ' ' << t1 << "\ndt "
      << dt << "\n";
  o.notes.push_back(
      "Both codes start from enduring's t = 0 state (" + std::to_string(n) +
      " spheres) and shear for the same time; means over the window t = " + std::to_string(t0) +
      " .. " + std::to_string(t1) + " with jackknife errors over " + std::to_string(nblocks) +
      " time blocks. The trajectories decorrelate "
      "within a few time units (chaos), so the two windows are independent samples.");
  return o;
}

} // namespace enduring::validation
