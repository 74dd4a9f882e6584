// Case 10: slow stress relaxation under environmental perturbations after a stop (Sec. IV,
// Eqs. 24-30; README.md). Branches of the shared pre-shear: every pre-shear state (each replica
// at several times >= 10 tau_g apart) stopped with random kicks and stopped without (the
// control), so that kicked and still branch b start from the same state; errors are over
// branches and so include the spread between starting states.
#include "validation/cases/branches.hpp"
#include "validation/cases/drivers.hpp"
#include "validation/cases/preshear.hpp"
#include "validation/cases/support.hpp"

#include "common/error.hpp"
#include "common/hdf5.hpp"
#include "common/stress.hpp"
#include "coupling/perturbed.hpp"
#include "dem/run/ensemble.hpp"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace enduring::validation {

namespace {

/// relaxation_fits of one replica's sigma_xz(t) over [t_b, t_end] (t_s = 0, the stop), up to
/// the first sample where sigma_xz is no longer positive: a branch the kicks relax completely
/// (the paper tier's first run: one of 8 in 50 time units) has no power law beyond that, and
/// *relaxed receives whether it happened.
RelaxationFits fit(const std::string& file, double t_b, double t_end, bool* relaxed = nullptr) {
  const h5::File f = h5::File::open_read(file);
  std::vector<double> t, s;
  bool gone = false;
  for (const auto& q : read_stress_series(f))
    if (q.time >= t_b - 1e-9 && q.time <= t_end + 1e-9) {
      const Mat3 m = q.total();
      const double v = 0.5 * (m(0, 2) + m(2, 0));
      if (!(v > 0.0)) {
        gone = true;
        break;
      }
      t.push_back(q.time);
      s.push_back(v);
    }
  if (relaxed)
    *relaxed = gone;
  return relaxation_fits(t, s, t_b);
}

/// Eq. 24's hazard fit of one run file's breaks and exposure by age, ages >= a_min.
law::HazardFit hazard(const std::string& file, double a_min) {
  const h5::File f = h5::File::open_read(file);
  const h5::Location g = f.open_group("age_statistics");
  return law::fit_hazard(g.read<double>("age_partition/edges"), g.read<double>("spectrum/breaks"),
                         g.read<double>("spectrum/exposure"), a_min);
}

} // namespace

CaseOutput run_slow_relaxation(const CaseContext& ctx) {
  const Preshear pre = shared_preshear(ctx);
  const KickPlan plan = kick_plan(ctx.tier);
  const double amplitude = plan.amplitude, kick_rate = plan.kick_rate, duration = plan.duration;
  const double t_b = plan.t_b;
  const SlowRuns runs = slow_relaxation_runs(ctx, pre);
  const std::string k_out = runs.kicked.file, s_out = runs.still.file;
  std::ofstream(ctx.work_dir / "runs.txt") << k_out << "\n" << s_out << "\n";
  const int n = pre.size();
  std::vector<double> cl, clog, curv, curv_err, decay, rms_p, rms_l, cl0, decay0, dcl, cp, cp0, dcp,
      cf;
  // Eq. 24 is tested on the contacts older than 1 (the long ages, formed during the shear):
  // fixed before the first run with statistics.
  const double a_min = 1.0;
  int fully_relaxed = 0; // kicked branches whose sigma_xz reached 0 inside the window
  double x_max = 0;
  std::ofstream per(ctx.work_dir / "branches.txt");
  per << "# branch replica state_time c_l c_l_without_kicks curvature relative_decay\n";
  for (int b = 0; b < n; ++b) {
    bool relaxed = false;
    const RelaxationFits q = fit(dem::replica_file(k_out, b), t_b, duration, &relaxed);
    fully_relaxed += relaxed;
    const RelaxationFits q0 = fit(dem::replica_file(s_out, b), t_b, duration);
    cl.push_back(q.c_l);
    clog.push_back(q.c_log);
    curv.push_back(q.curvature);
    curv_err.push_back(q.curvature_error);
    decay.push_back(q.decay);
    rms_p.push_back(q.rms_power);
    rms_l.push_back(q.rms_log);
    x_max = q.x_max;
    cl0.push_back(q0.c_l);
    decay0.push_back(q0.decay);
    dcl.push_back(q.c_l - q0.c_l); // paired: the same starting state with and without kicks
    // Eq. 24's c_p per branch; without kicks a branch may have too few breaks for a fit, and
    // then its c_p is the upper end of a zero count, about 1 break over its exposure / a.
    const law::HazardFit h = hazard(dem::replica_file(k_out, b), a_min);
    double h0 = 0.0;
    try {
      h0 = hazard(dem::replica_file(s_out, b), a_min).c_p;
    } catch (const InputError&) {
      h0 = 0.0;
    }
    cp.push_back(h.c_p);
    cp0.push_back(h0);
    dcp.push_back(h.c_p - h0);
    cf.push_back(h.c_p - q.c_l);
    per << b << " " << pre.branches[std::size_t(b)].replica << " "
        << pre.branches[std::size_t(b)].time << " " << q.c_l << " " << q0.c_l << " " << q.curvature
        << " " << q.decay << "\n";
  }
  CaseOutput o;
  const Measurement c = replica_mean(cl), c0 = replica_mean(cl0), d = replica_mean(decay),
                    C = replica_mean(curv);
  o.values["c_l"] = c;
  o.values["c_l_without_kicks"] = c0;
  o.values["c_log"] = replica_mean(clog);
  o.values["relative_decay"] = d;
  o.values["relative_decay_without_kicks"] = replica_mean(decay0);
  o.values["curvature"] = C;
  o.values["rms_residual_power"] = replica_mean(rms_p);
  o.values["rms_residual_log"] = replica_mean(rms_l);
  o.values["decay_in_sigma"] = {d.value / d.error, 0.0};
  o.values["c_l_in_sigma"] = {c.value / c.error, 0.0};
  const Measurement dc = replica_mean(dcl);
  o.values["c_l_kicked_minus_still"] = dc;
  o.values["kicks_speed_relaxation_in_sigma"] = {dc.value / dc.error, 0.0};
  // Eq. 24 (c_p) from the breaks by age over the kicks: per branch (errors over branches) and
  // pooled over the branches (the merged run file: the shape test of the hazard, h a = c_p).
  const Measurement c_p = replica_mean(cp), dc_p = replica_mean(dcp);
  o.values["c_p"] = c_p;
  o.values["c_p_without_kicks"] = replica_mean(cp0);
  o.values["c_p_in_sigma"] = {c_p.value / c_p.error, 0.0};
  o.values["kicks_raise_c_p_in_sigma"] = {dc_p.value / dc_p.error, 0.0};
  o.values["c_f"] = replica_mean(cf); // Eq. 28: c_l = c_p - c_f
  const law::HazardFit pooled = hazard(k_out, a_min);
  o.values["c_p_pooled"] = {pooled.c_p, pooled.c_p_error};
  o.values["hazard_age_exponent"] = {pooled.exponent, pooled.exponent_error};
  o.values["hazard_age_exponent_minus_one_in_sigma"] = {
      std::abs(pooled.exponent - 1.0) / pooled.exponent_error, 0.0};
  o.values["hazard_chi2_per_dof_c_p_over_a"] = {pooled.chi2_c_p / pooled.dof_c_p, 0.0};
  o.values["hazard_chi2_per_dof_constant"] = {pooled.chi2_constant / pooled.dof_constant, 0.0};
  o.values["breaks_older_than_1_kicked"] = {pooled.total_breaks, 0.0};
  {
    std::vector<std::vector<double>> rows;
    for (const law::HazardBin& hb : pooled.bins)
      rows.push_back({hb.lo, hb.hi, hb.a_eff, hb.breaks, hb.exposure, hb.rate * hb.a_eff,
                      hb.rate_error * hb.a_eff});
    write_csv(ctx.work_dir / "hazard.csv", "lo,hi,a_eff,breaks,exposure,h_a,h_a_error", rows);
  }
  // Beyond the criteria (found after the first branched run, so not one of them): the spread
  // over states is heavy-tailed (states in a low-stress excursion relax far faster under the
  // same kicks), so the mean over few branches is noisy; the number of states the kicks relax
  // faster and the median c_l say what the mean cannot.
  int faster = 0;
  for (double x : dcl)
    faster += x > 0.0;
  o.values["branches_relaxed_faster_by_kicks"] = {double(faster), 0.0};
  o.values["branches"] = {double(n), 0.0};
  o.values["branches_fully_relaxed_by_kicks"] = {double(fully_relaxed), 0.0};
  std::vector<double> sorted = cl;
  std::sort(sorted.begin(), sorted.end());
  o.values["c_l_median"] = {0.5 * (sorted[std::size_t(n - 1) / 2] + sorted[std::size_t(n) / 2]),
                            0.0};
  // Eq. 30's argument: the laws differ in the curvature of ln sigma against ln t, C = 0 against
  // -c^2/2. Their separation now, in standard errors of C, and the ln-time range X at which it
  // would reach 3 (at a fixed number of samples the error of a quadratic coefficient falls as
  // 1/X^2), as the time after the stop.
  const double expected = 0.5 * c.value * c.value;
  const double sep = expected / C.error;
  o.values["log_vs_power_separation_in_sigma"] = {sep, 0.0};
  o.values["curvature_in_sigma"] = {C.value / C.error, 0.0};
  const double x_needed = x_max * std::sqrt(3.0 / std::max(sep, 1e-300));
  o.values["time_to_tell_the_laws_apart"] = {t_b * std::exp(x_needed), 0.0};
  o.values["ln_time_range"] = {x_max, 0.0};
  o.notes.push_back(
      "Kicks of amplitude " + std::to_string(amplitude) + " at " + std::to_string(kick_rate) +
      " per particle per unit time from t_b = 0.5 after the stop; fits over [t_b, " +
      std::to_string(duration) + "]; " + std::to_string(n) +
      " branches (every pre-shear state, kicked and unkicked; values are branch means, errors "
      "their standard errors, which include the spread between starting states; the kicks' "
      "effect is the paired difference per state). The curvature test: ln sigma = A + B x + C x^2 "
      "with x = ln(t/t_b); the power "
      "law has C = 0, the logarithmic law C = -c^2/2.");
  return o;
}

} // namespace enduring::validation
