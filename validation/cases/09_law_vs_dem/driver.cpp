// Case 09: the law calibrated on cases 02 and 06 predicts cases 07 and 08 (README.md). Status
// `info`: the errors are findings about the closure, not criteria to tune it to.
#include "validation/cases/branches.hpp"
#include "validation/cases/calibration.hpp"
#include "validation/cases/drivers.hpp"
#include "validation/cases/preshear.hpp"
#include "validation/cases/support.hpp"

#include "common/hdf5.hpp"
#include "common/stress.hpp"
#include "coupling/law.hpp"
#include "coupling/law_prm.hpp"
#include "dem/run/ensemble.hpp"

#include <cmath>
#include <fstream>
#include <sstream>

namespace enduring::validation {

namespace {

constexpr double pi = 3.14159265358979323846;

/// Steps the law in simple shear v_x = gamma_dot(t) z, L = gamma_dot e_x (x) e_z, over
/// [t0, t0 + duration] in `steps` equal steps, each at the exact mean rate of the step
/// (`integral(t)` is the strain since t0), appending the stress after every step.
template <class Integral>
void drive(const law::Law& law, law::State& s, double t0, double duration, long steps,
           Integral integral, std::vector<StressSample>& out) {
  const double h = duration / double(steps);
  for (long j = 0; j < steps; ++j) {
    Mat3 L = Mat3::Zero();
    L(0, 2) = (integral(h * double(j + 1)) - integral(h * double(j))) / h;
    law.step(s, L, h, false);
    out.push_back(StressSample{t0 + h * double(j + 1), law.stress(s), Mat3::Zero()});
  }
}

double sxz(const Mat3& m) {
  return 0.5 * (m(0, 2) + m(2, 0));
}

/// Mean sigma_xz and pressure of samples with a <= time < b.
std::pair<double, double> means(const std::vector<StressSample>& v, double a, double b) {
  double s = 0, p = 0;
  int n = 0;
  for (const auto& x : v)
    if (x.time >= a && x.time < b)
      s += sxz(x.total()), p += x.pressure(), ++n;
  return {s / n, p / n};
}

/// Relative error of a prediction against a measurement, with the measurement's error carried.
Measurement relative(double predicted, const Measurement& measured) {
  return {predicted / measured.value - 1.0,
          std::abs(predicted / measured.value) * measured.error / std::abs(measured.value)};
}

} // namespace

CaseOutput run_law_vs_dem(const CaseContext& ctx) {
  CaseOutput o;
  o.info_only = true;
  // 1. Calibration: `enduring fit` on case 02's linear ensemble (gamma_dot = 0.1) and case 06's
  //    runs at every shear rate.
  const std::string law_file = calibrated_law(ctx);
  const law::Law law(law::read_file(law_file));

  // 2. The law through the pre-shear (from an empty state, as the DEM from contact-free
  //    spheres), then branched like the DEM: stopped, and oscillated at each period.
  const Preshear pre = shared_preshear(ctx);
  const double t_stop = pre.duration, rate = pre.rate;
  std::vector<StressSample> law_pre{StressSample{0.0, Mat3::Zero(), Mat3::Zero()}};
  law::State steady = law.initial_state();
  const double dt_steady = 1e-3;
  drive(
      law, steady, 0.0, t_stop, std::lround(t_stop / dt_steady), [&](double t) { return rate * t; },
      law_pre);

  // Steady state: the law against the DEM pre-shear's last fifth (replica means).
  std::vector<double> dem_s, dem_p;
  std::vector<std::vector<StressSample>> dem_pre(std::size_t(pre.replicas));
  for (int r = 0; r < pre.replicas; ++r) {
    dem_pre[std::size_t(r)] =
        read_stress_series(h5::File::open_read(dem::replica_file(pre.run_file, r)));
    const auto m = means(dem_pre[std::size_t(r)], 0.8 * t_stop, t_stop);
    dem_s.push_back(m.first);
    dem_p.push_back(m.second);
  }
  const auto law_steady = means(law_pre, 0.8 * t_stop, t_stop + 1e-9);
  const Measurement ds = replica_mean(dem_s), dp = replica_mean(dem_p);
  o.values["steady_shear_stress_dem"] = ds;
  o.values["steady_shear_stress_law"] = {law_steady.first, 0};
  o.values["steady_shear_stress_rel_error"] = relative(law_steady.first, ds);
  o.values["steady_pressure_dem"] = dp;
  o.values["steady_pressure_law"] = {law_steady.second, 0};
  o.values["steady_pressure_rel_error"] = relative(law_steady.second, dp);

  // 3. The stop (case 07): the same measures of the same histories.
  const double t_end = t_stop + stop_duration(ctx.tier);
  {
    // The DEM as case 07 measures it: every pre-shear state's branch, stop at t = 0, the drops
    // of the branch-mean history with delete-one-branch jackknife errors (the state-to-state
    // spread); the law's single history with the same measures and window.
    const std::string stop = shear_stop_run(ctx, pre).file;
    const double window = stop_window(ctx.tier);
    const int n = pre.size();
    std::vector<std::vector<StressSample>> dem_hist;
    for (int b = 0; b < n; ++b)
      dem_hist.push_back(branch_history(pre, stop, b, window + 2.5));
    auto of_mean = [&](double StopMetrics::*field) {
      return branch_jackknife(n, [&](const std::vector<bool>& use) {
        return stop_metrics(mean_history(dem_hist, use), 0.0, t_end - t_stop, window).*field;
      });
    };
    law::State s = steady;
    std::vector<StressSample> law_hist = law_pre;
    drive(
        law, s, t_stop, t_end - t_stop, std::lround((t_end - t_stop) / dt_steady),
        [](double) { return 0.0; }, law_hist);
    const StopMetrics lm = stop_metrics(law_hist, t_stop, t_end, window);
    const Measurement dsd = of_mean(&StopMetrics::shear_drop),
                      dnd = of_mean(&StopMetrics::normal_drop);
    o.values["stop_shear_drop_dem"] = dsd;
    o.values["stop_shear_drop_law"] = {lm.shear_drop, 0};
    o.values["stop_shear_drop_difference_in_sigma"] = {(lm.shear_drop - dsd.value) / dsd.error, 0};
    o.values["stop_normal_drop_dem"] = dnd;
    o.values["stop_normal_drop_law"] = {lm.normal_drop, 0};
    o.values["stop_drop_time_law"] = {lm.drop_time, 0};
    // The overlay (figures.py): time from 2 before the stop, DEM replica mean and the law.
    std::vector<std::vector<double>> rows;
    for (std::size_t i = 0; i < law_hist.size(); i += 10) {
      const double t = law_hist[i].time;
      if (t < t_stop - 2.0)
        continue;
      double s_dem = 0, p_dem = 0;
      int n = 0;
      for (const auto& h : dem_hist)
        for (const auto& x : h)
          if (std::abs(x.time - (t - t_stop)) < 0.005)
            s_dem += sxz(x.total()), p_dem += x.pressure(), ++n;
      if (n == 0)
        continue;
      rows.push_back(
          {t - t_stop, s_dem / n, sxz(law_hist[i].total()), p_dem / n, law_hist[i].pressure()});
    }
    write_csv(ctx.work_dir / "stop.csv", "t_minus_t_stop,sxz_dem,sxz_law,p_dem,p_law", rows);
  }

  // 4. The oscillations (case 08): lock-in of the law's history and of the DEM branches.
  std::vector<std::vector<double>> table;
  for (const OscillationPlan& p : oscillation_plans()) {
    const std::string tag = period_tag(p.period);
    const std::string out = oscillation_run(ctx, pre, p).file;
    std::vector<Cycle> dem_cycles;
    for (int b = 0; b < pre.size(); ++b) // every branch of case 08's run
      for (const Cycle& c :
           lock_in(read_stress_series(h5::File::open_read(dem::replica_file(out, b))), 0.0,
                   p.period, oscillation_amplitude, p.cycles))
        dem_cycles.push_back(c);
    law::State s = steady;
    std::vector<StressSample> law_osc;
    const double w = 2 * pi / p.period, g0 = oscillation_amplitude;
    drive(
        law, s, 0.0, p.period * p.cycles, 100L * p.cycles,
        [&](double t) { return g0 / w * (1.0 - std::cos(w * t)); }, law_osc);
    const std::vector<Cycle> law_cycles = lock_in(law_osc, 0.0, p.period, g0, p.cycles);
    const Measurement lag_d = mean_of(dem_cycles, &Cycle::lag),
                      gs_d = mean_of(dem_cycles, &Cycle::g_storage),
                      gl_d = mean_of(dem_cycles, &Cycle::g_loss);
    const Measurement lag_l = mean_of(law_cycles, &Cycle::lag),
                      gs_l = mean_of(law_cycles, &Cycle::g_storage),
                      gl_l = mean_of(law_cycles, &Cycle::g_loss);
    o.values["lag_T" + tag + "_dem"] = lag_d;
    o.values["lag_T" + tag + "_law"] = lag_l;
    o.values["storage_modulus_T" + tag + "_dem"] = gs_d;
    o.values["storage_modulus_T" + tag + "_law"] = gs_l;
    o.values["storage_modulus_T" + tag + "_rel_error"] = relative(gs_l.value, gs_d);
    o.values["loss_modulus_T" + tag + "_dem"] = gl_d;
    o.values["loss_modulus_T" + tag + "_law"] = gl_l;
    table.push_back({p.period, lag_d.value, lag_d.error, lag_l.value, gs_d.value, gs_d.error,
                     gs_l.value, gl_d.value, gl_d.error, gl_l.value});
    if (tag == "0.001" || tag == "0.01") {
      std::vector<std::vector<double>> rows;
      double strain = 0;
      for (const auto& x : law_osc) {
        strain = g0 / w * (1.0 - std::cos(w * x.time));
        rows.push_back({x.time, strain, sxz(x.total())});
      }
      write_csv(ctx.work_dir / ("osc_law_" + tag + ".csv"), "t,strain,sxz_law", rows);
      std::ofstream(ctx.work_dir / ("osc_" + tag + ".run")) << out << "\n";
    }
  }
  write_csv(ctx.work_dir / "oscillation.csv",
            "period,lag_dem,lag_dem_err,lag_law,Gs_dem,Gs_dem_err,Gs_law,Gl_dem,Gl_dem_err,Gl_law",
            table);
  o.notes.push_back("The law: `enduring fit` on case 02's linear ensemble, case 06's " +
                    std::to_string(relaxation_rates(ctx.tier).size()) +
                    " shear rates and case 08's storage moduli (fit report: fit.log, parameters: "
                    "law.prm), run at a material "
                    "point through the pre-shear from an empty state and branched like the DEM.");
  o.notes.push_back("DEM: the shared pre-shear (" + std::to_string(pre.replicas) +
                    " replicas: the steady values) and the " + std::to_string(pre.size()) +
                    " branches of cases 07 and 08 (one per pre-shear state); errors are the "
                    "DEM's (replica standard errors, delete-one-branch jackknife for the stop, "
                    "cycle standard errors for the oscillations), the law's values are "
                    "deterministic.");
  return o;
}

} // namespace enduring::validation
