// Case 08: oscillatory shear from a sheared state (Figs. 10-11; README.md). Each period is a
// branch of the shared pre-shear (two replicas); each whole cycle after the first is one
// lock-in measurement, and the cycles of both replicas give means and standard errors.
#include "validation/cases/drivers.hpp"
#include "validation/cases/preshear.hpp"
#include "validation/cases/support.hpp"

#include "common/hdf5.hpp"
#include "common/stress.hpp"
#include "dem/run/ensemble.hpp"

#include <Eigen/Dense>

#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

namespace enduring::validation {

namespace {

constexpr double pi = 3.14159265358979323846;

/// Per-cycle lock-in of sigma_xz against the strain: over one whole cycle fit
/// sigma = c0 + c1 (t - t_mid) + a sin(w t) + b cos(w t). With gamma_dot = g0 sin(w t) the
/// oscillating strain is -gamma_0 cos(w t), gamma_0 = g0 / w: G' gamma_0 = -b (in phase with
/// the strain), G'' gamma_0 = a (in phase with the rate), delta = atan2(a, -b), and the energy
/// dissipated per unit volume and cycle is pi gamma_0 a (the area of the loop).
struct Cycle {
  double g_storage, g_loss, lag, dissipated, background, slope, peak;
};

std::vector<Cycle> lock_in(const std::string& file, double period, double g0, int cycles) {
  const h5::File f = h5::File::open_read(file);
  const auto samples = read_stress_series(f);
  const double w = 2 * pi / period, gamma0 = g0 / w;
  std::vector<Cycle> out;
  for (int c = 1; c < cycles; ++c) { // the first cycle is the switch from steady shear
    const double t0 = c * period, t1 = (c + 1) * period, tm = 0.5 * (t0 + t1);
    std::vector<std::array<double, 5>> rows;
    for (const auto& s : samples)
      if (s.time >= t0 - 1e-12 * period && s.time < t1 - 1e-9 * period) {
        const Mat3 x = s.total();
        rows.push_back({1.0, (s.time - tm) / period, std::sin(w * s.time), std::cos(w * s.time),
                        0.5 * (x(0, 2) + x(2, 0))});
      }
    if (rows.size() < 8)
      continue;
    Eigen::MatrixXd A(rows.size(), 4);
    Eigen::VectorXd y(rows.size());
    for (std::size_t i = 0; i < rows.size(); ++i) {
      for (int k = 0; k < 4; ++k)
        A(Eigen::Index(i), k) = rows[i][std::size_t(k)];
      y(Eigen::Index(i)) = rows[i][4];
    }
    const Eigen::VectorXd p = A.colPivHouseholderQr().solve(y);
    Cycle q;
    q.g_storage = -p(3) / gamma0;
    q.g_loss = p(2) / gamma0;
    q.lag = std::atan2(p(2), -p(3));
    q.dissipated = pi * gamma0 * p(2);
    q.background = p(0);
    q.slope = p(1) / period;
    q.peak = y.maxCoeff();
    out.push_back(q);
  }
  return out;
}

Measurement mean_of(const std::vector<Cycle>& cs, double Cycle::*field) {
  std::vector<double> v;
  for (const auto& c : cs)
    v.push_back(c.*field);
  return replica_mean(v);
}

std::string name_of(double period) {
  std::ostringstream o;
  o << period;
  return o.str();
}

} // namespace

CaseOutput run_oscillatory_shear(const CaseContext& ctx) {
  const Preshear pre = shared_preshear(ctx);
  const double g0 = 0.1; // the paper's rate amplitude
  struct Plan {
    double period;
    int cycles;
  };
  const std::vector<Plan> plans = {{1e-4, 20}, {1e-3, 20}, {3e-3, 20}, {1e-2, 20}, {1e-1, 10}};
  CaseOutput o;
  std::ofstream table(ctx.work_dir / "lock_in.txt");
  table << "# period cycles gamma_0 G' G'_err G'' G''_err lag lag_err W W_err\n";
  std::map<double, std::vector<Cycle>> all;
  for (const Plan& p : plans) {
    const std::string tag = name_of(p.period);
    const std::filesystem::path prm = ctx.work_dir / ("osc_" + tag + ".prm");
    std::ofstream(prm) << "subsection Particles\n  set Preparation = state\n  set State file = "
                       << state_list(pre) << "\nend\n"
                       << "subsection Schedule\n  set Segments = oscillate(amplitude=" << g0
                       << ", period=" << p.period << ", cycles=" << p.cycles << ")\nend\n"
                       << "subsection Age statistics\n  set Enabled = false\nend\n"
                       << "subsection Output\n  set Sample interval = " << p.period / 50
                       << "\n  set VTU = false\nend\n";
    const std::string out = (ctx.work_dir / ("osc_" + tag + ".h5")).string();
    run_enduring({"dem", prm.string(), "-o", out, "--quiet"}, pre.replicas,
                 (ctx.work_dir / ("osc_" + tag + ".log")).string());
    std::vector<Cycle> cs;
    for (int r = 0; r < pre.replicas; ++r)
      for (const Cycle& c : lock_in(dem::replica_file(out, r), p.period, g0, p.cycles))
        cs.push_back(c);
    all[p.period] = cs;
    const Measurement gs = mean_of(cs, &Cycle::g_storage), gl = mean_of(cs, &Cycle::g_loss),
                      lag = mean_of(cs, &Cycle::lag), W = mean_of(cs, &Cycle::dissipated);
    o.values["lag_T" + tag] = lag;
    o.values["storage_modulus_T" + tag] = gs;
    o.values["loss_modulus_T" + tag] = gl;
    o.values["dissipated_per_cycle_T" + tag] = W;
    table << p.period << " " << cs.size() << " " << g0 * p.period / (2 * pi) << " " << gs.value
          << " " << gs.error << " " << gl.value << " " << gl.error << " " << lag.value << " "
          << lag.error << " " << W.value << " " << W.error << "\n";
  }
  // The paper's contrast between T = 1e-3 and 1e-2, and the decay of the stress peaks at 1e-2
  // (the background relaxing while the material is oscillated, Fig. 11).
  const Measurement l3 = o.values["lag_T0.001"], l2 = o.values["lag_T0.01"];
  o.values["lag_increase_1e-3_to_1e-2_in_sigma"] = {
      (l2.value - l3.value) / std::hypot(l2.error, l3.error), 0.0};
  const Measurement loss2 = o.values["loss_modulus_T0.01"];
  o.values["loss_T1e-2_in_sigma"] = {loss2.value / loss2.error, 0.0};
  const Measurement slope = mean_of(all[1e-2], &Cycle::slope);
  o.values["peak_decay_rate_T1e-2_in_sigma"] = {-slope.value / slope.error, 0.0};
  o.values["background_slope_T1e-2"] = slope;
  o.notes.push_back("Branches of the shared pre-shear (" + std::to_string(pre.replicas) +
                    " replicas, " + name_of(pre.duration) +
                    " time units at 0.1); per period, each whole cycle after the first is one "
                    "lock-in measurement; means and standard errors over the cycles of both "
                    "replicas (cycles are treated as independent).");
  return o;
}

} // namespace enduring::validation
