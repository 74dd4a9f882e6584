// Case 08: oscillatory shear from a sheared state (Figs. 10-11; README.md). Each period is a
// branched run of the shared pre-shear, one MPI rank per pre-shear state; each whole cycle after
// the first is one lock-in measurement, averaged per branch; means and standard errors are over
// branches (so they include the spread between starting states).
#include "validation/cases/branches.hpp"
#include "validation/cases/drivers.hpp"
#include "validation/cases/preshear.hpp"
#include "validation/cases/support.hpp"

#include "common/hdf5.hpp"
#include "common/stress.hpp"
#include "dem/run/ensemble.hpp"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>

namespace enduring::validation {

namespace {

constexpr double pi = 3.14159265358979323846;

/// The cycle means of one branch at one period; lag_springs is the lag of the stress without
/// the normal dashpots' part (series/sigma_contact_dashpot, docs/hdf5.md).
struct BranchCycles {
  double g_storage = 0, g_loss = 0, lag = 0, dissipated = 0, slope = 0, lag_springs = 0;
};

/// A branch's stress series without the normal dashpots' part of the contact stress (the
/// R_e v_r term of Eq. 8, recorded per sample beside /stress/contact).
std::vector<StressSample> without_dashpots(const h5::File& f) {
  std::vector<StressSample> s = read_stress_series(f);
  h5::Shape shape;
  const std::vector<double> d = f.read<double>("series/sigma_contact_dashpot", &shape);
  if (shape.at(0) != s.size())
    throw std::runtime_error("series/sigma_contact_dashpot and /stress have different rows");
  for (std::size_t i = 0; i < s.size(); ++i)
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b)
        s[i].contact(a, b) -= d[9 * i + std::size_t(3 * a + b)];
  return s;
}

BranchCycles cycle_mean(const std::vector<Cycle>& cs) {
  BranchCycles m;
  const double n = double(cs.size());
  for (const Cycle& c : cs) {
    m.g_storage += c.g_storage / n;
    m.g_loss += c.g_loss / n;
    m.lag += c.lag / n;
    m.dissipated += c.dissipated / n;
    m.slope += c.slope / n;
  }
  return m;
}

Measurement over_branches(const std::vector<BranchCycles>& b, double BranchCycles::*field) {
  std::vector<double> v;
  for (const auto& x : b)
    v.push_back(x.*field);
  return replica_mean(v);
}

} // namespace

CaseOutput run_oscillatory_shear(const CaseContext& ctx) {
  const Preshear pre = shared_preshear(ctx);
  const double g0 = oscillation_amplitude;
  const int n = pre.size();
  CaseOutput o;
  std::map<double, std::vector<BranchCycles>> all; // per period, per branch
  for (const OscillationPlan& p : oscillation_plans()) {
    const std::string tag = period_tag(p.period);
    const std::string out = oscillation_run(ctx, pre, p).file;
    std::ofstream(ctx.work_dir / ("osc_" + tag + ".run")) << out << "\n";
    for (int b = 0; b < n; ++b) {
      const h5::File f = h5::File::open_read(dem::replica_file(out, b));
      BranchCycles c = cycle_mean(lock_in(read_stress_series(f), 0.0, p.period, g0, p.cycles));
      c.lag_springs = cycle_mean(lock_in(without_dashpots(f), 0.0, p.period, g0, p.cycles)).lag;
      all[p.period].push_back(c);
    }
  }
  // The dashpot's share. At T = 1e-4 a whole branch (20 cycles, 2e-3 time units) is shorter
  // than the binary collision time t_c = 5e-3, so no contact breaks within it and its loss is
  // viscous: the normal dashpots of Eq. 8, whose stress is in phase with the strain rate,
  // eta gamma_dot. Per branch eta = G''(1e-4) / omega(1e-4); the stress net of the dashpots at
  // period T then has the loss G''(T) - eta omega_T and the lag atan2(that, G'(T)). This is the
  // lag of the stress the paper's argument is about (contacts that break within a cycle, Fig. 1;
  // Sec. "oscillatory shear"); it assumes eta does not depend on the frequency between 1e-4
  // and T, which the measured G''/omega checks (lock_in.txt, viscosity column).
  const double t_ref = oscillation_plans().front().period;
  std::ofstream table(ctx.work_dir / "lock_in.txt");
  table << "# period branches gamma_0 G' G'_err G'' G''_err lag lag_err W W_err G''/omega "
           "G''/omega_err lag_net_of_dashpot lag_net_err\n";
  for (const OscillationPlan& p : oscillation_plans()) {
    const std::string tag = period_tag(p.period);
    const auto& bs = all[p.period];
    const Measurement gs = over_branches(bs, &BranchCycles::g_storage),
                      gl = over_branches(bs, &BranchCycles::g_loss),
                      lag = over_branches(bs, &BranchCycles::lag),
                      W = over_branches(bs, &BranchCycles::dissipated);
    const double w = 2 * pi / p.period, w_ref = 2 * pi / t_ref;
    std::vector<double> net, visc;
    for (int b = 0; b < n; ++b) {
      const double eta = all[t_ref][std::size_t(b)].g_loss / w_ref;
      const BranchCycles& c = bs[std::size_t(b)];
      net.push_back(lag_net_of_viscous(c.g_storage, c.g_loss, eta, w));
      visc.push_back(c.g_loss / w);
    }
    const Measurement ln = replica_mean(net), v = replica_mean(visc);
    o.values["lag_T" + tag] = lag;
    o.values["lag_net_of_dashpot_T" + tag] = ln;
    o.values["lag_without_dashpots_T" + tag] = over_branches(bs, &BranchCycles::lag_springs);
    o.values["storage_modulus_T" + tag] = gs;
    o.values["loss_modulus_T" + tag] = gl;
    o.values["loss_over_omega_T" + tag] = v;
    o.values["dissipated_per_cycle_T" + tag] = W;
    table << p.period << " " << bs.size() << " " << g0 * p.period / (2 * pi) << " " << gs.value
          << " " << gs.error << " " << gl.value << " " << gl.error << " " << lag.value << " "
          << lag.error << " " << W.value << " " << W.error << " " << v.value << " " << v.error
          << " " << ln.value << " " << ln.error << "\n";
  }
  // The total stress's lag at 1e-3 against the dashpot's alone, atan(eta omega / G'): how much
  // of it the dashpots explain.
  {
    std::vector<double> share;
    const double w3 = 2 * pi / 1e-3, w_ref = 2 * pi / t_ref;
    for (int b = 0; b < n; ++b) {
      const double eta = all[t_ref][std::size_t(b)].g_loss / w_ref;
      const BranchCycles& c = all[1e-3][std::size_t(b)];
      share.push_back(std::atan2(eta * w3, c.g_storage) / c.lag);
    }
    o.values["dashpot_share_of_lag_T0.001"] = replica_mean(share);
  }
  // The paper's contrast between T = 1e-3 and 1e-2, and the decay of the stress peaks at 1e-2
  // (the background relaxing while the material is oscillated, Fig. 11).
  // Paired per branch (the same starting state at both periods), in standard errors.
  const double w_ref = 2 * pi / t_ref;
  auto increase_in_sigma = [&](bool net) {
    std::vector<double> d;
    for (int k = 0; k < n; ++k) {
      const double eta = net ? all[t_ref][std::size_t(k)].g_loss / w_ref : 0.0;
      auto lag = [&](double period) {
        const BranchCycles& c = all[period][std::size_t(k)];
        return net ? lag_net_of_viscous(c.g_storage, c.g_loss, eta, 2 * pi / period) : c.lag;
      };
      d.push_back(lag(1e-2) - lag(1e-3));
    }
    const Measurement m = replica_mean(d);
    return Measurement{m.value / m.error, 0.0};
  };
  o.values["lag_increase_1e-3_to_1e-2_in_sigma"] = increase_in_sigma(false);
  o.values["lag_net_increase_1e-3_to_1e-2_in_sigma"] = increase_in_sigma(true);
  {
    std::vector<double> d;
    for (int k = 0; k < n; ++k)
      d.push_back(all[1e-2][std::size_t(k)].lag_springs - all[1e-3][std::size_t(k)].lag_springs);
    const Measurement m = replica_mean(d);
    o.values["lag_without_dashpots_increase_1e-3_to_1e-2_in_sigma"] = {m.value / m.error, 0.0};
  }
  const Measurement loss2 = o.values["loss_modulus_T0.01"];
  o.values["loss_T1e-2_in_sigma"] = {loss2.value / loss2.error, 0.0};
  const Measurement slope = over_branches(all[1e-2], &BranchCycles::slope);
  o.values["peak_decay_rate_T1e-2_in_sigma"] = {-slope.value / slope.error, 0.0};
  o.values["background_slope_T1e-2"] = slope;
  std::ostringstream note;
  note << n << " branches of the shared pre-shear (" << pre.replicas << " replicas, each at "
       << n / pre.replicas << " times >= 10 tau_g apart, the last at t = " << pre.duration
       << ", sheared at 0.1); per branch and period, the mean over its whole "
          "cycles after the first (lock-in); values are branch means, errors their standard "
          "errors. The lag without the dashpots locks in on the stress minus the normal "
          "dashpots' part (series/sigma_contact_dashpot); the lag net of the dashpots, its "
          "cross-check, subtracts eta omega with eta = G''/omega at T = 1e-4 (no contact "
          "breaks within that branch).";
  o.notes.push_back(note.str());
  return o;
}

} // namespace enduring::validation
