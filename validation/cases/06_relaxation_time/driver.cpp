// Case 06: the long-age relaxation time against the shear rate, tau_g gamma_dot = c_s
// (Eq. 23) (README.md).
#include "validation/cases/branches.hpp"
#include "validation/cases/drivers.hpp"
#include "validation/cases/support.hpp"

#include "common/hdf5.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <future>
#include <sstream>

namespace enduring::validation {

namespace {

struct RatePoint {
  double rate = 0;
  int seed = 0;
  Measurement tau, tau_hazard, c_s;
  double pressure = 0, inertial = 0;
};

RatePoint run_rate(const CaseContext& ctx, double rate, int seed) {
  double start = 0, end = 0;
  const SharedRun r = relaxation_rate_run(ctx, rate, seed, &start, &end);
  std::ostringstream name;
  name << "rate_" << rate << "_seed" << seed;
  RatePoint p;
  p.rate = rate;
  p.seed = seed;
  const Series tau = read_dataset(r.file, "tail/tau_g");
  const Series haz = read_dataset(r.file, "tail/tau_hazard");
  p.tau = {tau.value[0], tau.error[0]};
  p.tau_hazard = {haz.value[0], haz.error[0]};
  p.c_s = {tau.value[0] * rate, tau.error[0] * rate};
  const h5::File f = h5::File::open_read(r.file);
  const auto t = f.read<double>("series/time");
  const auto pr = f.read<double>("series/pressure");
  double s = 0;
  int n = 0;
  for (std::size_t i = 0; i < t.size(); ++i)
    if (t[i] >= start && t[i] <= end + 1e-9)
      s += pr[i], ++n;
  p.pressure = s / n;
  // I = gamma_dot d sqrt(rho / p), d = 2R = 2, rho = m / (4/3 pi R^3) with m = R = 1.
  p.inertial = rate * 2.0 * std::sqrt(1.0 / (4.0 / 3.0 * M_PI) / p.pressure);
  std::ofstream(ctx.work_dir / (name.str() + ".run")) << r.file << "\n";
  return p;
}

// The inverse-variance mean of one rate's runs, its error scaled by `scale`.
Measurement weighted_mean(const std::vector<Measurement>& m, double scale) {
  double w = 0, wy = 0;
  for (const auto& x : m) {
    w += 1.0 / (x.error * x.error);
    wy += x.value / (x.error * x.error);
  }
  return {wy / w, scale / std::sqrt(w)};
}

} // namespace

CaseOutput run_relaxation_time(const CaseContext& ctx) {
  const bool quick = ctx.tier == Tier::quick;
  const std::vector<double> rates = relaxation_rates(ctx.tier);
  const std::vector<int> seeds = relaxation_seeds(ctx.tier);
  const double transient = quick ? 0.5 : 1.0, window = quick ? 1.0 : 4.0;
  // One run per rate and seed. Single-rank runs on two lanes (the machine's two cores): the
  // longest runs first, each to the lane with less simulated time so far (the slowest rate
  // alone is about as long as all the others, so pairing them in order would leave one core
  // idle for most of the case).
  struct Job {
    double rate;
    int seed;
  };
  std::vector<Job> jobs;
  for (int seed : seeds)
    for (double rate : rates)
      jobs.push_back({rate, seed});
  std::vector<RatePoint> pts(jobs.size());
  std::vector<std::size_t> order(jobs.size());
  for (std::size_t i = 0; i < order.size(); ++i)
    order[i] = i;
  auto length = [&](std::size_t i) { return (transient + window) / jobs[i].rate; };
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return length(a) > length(b); });
  std::vector<std::size_t> lane[2];
  double load[2] = {0.0, 0.0};
  for (std::size_t i : order) {
    const int l = load[0] <= load[1] ? 0 : 1;
    lane[l].push_back(i);
    load[l] += length(i);
  }
  auto run_lane = [&](int l) {
    for (std::size_t i : lane[l])
      pts[i] = run_rate(ctx, jobs[i].rate, jobs[i].seed);
  };
  auto other = std::async(std::launch::async, run_lane, 1);
  run_lane(0);
  other.get();

  // With several seeds per rate, the seeds' scatter about their mean is pure run-to-run error
  // (the same input but the seed): chi^2_pure = sum over rates and seeds of ((ln tau - its
  // rate's weighted mean) / error)^2 on (seeds - 1) x rates degrees of freedom. When it exceeds
  // its dof the time-block errors are too small for a whole run, and every run's error is
  // multiplied by sqrt(chi^2_pure / dof) (never shrunk). The slope's own chi^2 then still shows
  // any lack of fit of the line. One seed (quick tier): no scaling.
  CaseOutput o;
  auto log_tau = [](const RatePoint& p) {
    return Measurement{std::log(p.tau.value), p.tau.error / p.tau.value};
  };
  double chi2_pure = 0;
  int dof_pure = 0;
  for (double rate : rates) {
    std::vector<Measurement> m;
    for (const auto& p : pts)
      if (p.rate == rate)
        m.push_back(log_tau(p));
    const Measurement mean = weighted_mean(m, 1.0);
    for (const auto& x : m)
      chi2_pure += std::pow((x.value - mean.value) / x.error, 2);
    dof_pure += int(m.size()) - 1;
  }
  const double scale = dof_pure > 0 ? std::sqrt(std::max(1.0, chi2_pure / dof_pure)) : 1.0;
  if (dof_pure > 0) {
    o.values["seed_scatter_chi2_per_dof"] = {chi2_pure / dof_pure, 0};
    o.values["error_scale_from_seed_scatter"] = {scale, 0};
  }

  std::vector<double> x, y, e;
  std::vector<std::vector<double>> rows;
  for (const auto& p : pts) {
    x.push_back(std::log(p.rate));
    y.push_back(std::log(p.tau.value));
    e.push_back(scale * p.tau.error / p.tau.value);
    rows.push_back({p.rate, double(p.seed), p.tau.value, p.tau.error, p.tau_hazard.value,
                    p.tau_hazard.error, p.c_s.value, p.c_s.error, p.inertial, p.pressure});
    if (seeds.size() > 1) {
      std::ostringstream k;
      k << p.rate << "_seed_" << p.seed;
      o.values["tau_g_rate_" + k.str()] = p.tau;
    }
  }
  // Per rate: the seeds' weighted means (errors scaled as above); the pressure and I averaged.
  for (double rate : rates) {
    std::vector<Measurement> tau, haz, cs;
    double pressure = 0, inertial = 0;
    int n = 0;
    for (const auto& p : pts)
      if (p.rate == rate) {
        tau.push_back(p.tau);
        haz.push_back(p.tau_hazard);
        cs.push_back(p.c_s);
        pressure += p.pressure;
        inertial += p.inertial;
        ++n;
      }
    std::ostringstream k;
    k << rate;
    o.values["tau_g_rate_" + k.str()] = weighted_mean(tau, scale);
    o.values["tau_hazard_rate_" + k.str()] = weighted_mean(haz, scale);
    o.values["c_s_rate_" + k.str()] = weighted_mean(cs, scale);
    o.values["inertial_number_rate_" + k.str()] = {inertial / n, 0};
    o.values["pressure_rate_" + k.str()] = {pressure / n, 0};
  }
  const LineFit l = fit_line(x, y, e);
  o.values["slope_dlntau_dlnrate"] = {l.slope, l.slope_error};
  o.values["slope_fit_chi2_z"] = {chi2_z(l.chi2, l.dof), 0};
  o.values["c_s_fit_at_rate_0.1"] = {std::exp(l.intercept + l.slope * std::log(0.1)) * 0.1, 0};
  write_csv(ctx.work_dir / "rates.csv",
            "rate,seed,tau_g,tau_g_err,tau_hazard,tau_hazard_err,c_s,c_s_err,I,p", rows);
  std::ostringstream note;
  note << (quick ? "500" : "1372") << " spheres per run, " << seeds.size()
       << (seeds.size() > 1 ? " seeds" : " seed") << " per rate; window strain " << window
       << " after a strain of " << transient
       << " at the rate; tau_g from the maximum-likelihood fit of P_g beyond Tail start = "
          "0.2/rate, errors from the window's time blocks";
  if (dof_pure > 0)
    note << ", scaled by " << scale << " = sqrt(chi^2/dof) of the seeds' scatter (chi^2 "
         << chi2_pure << " on " << dof_pure << " dof)";
  note << "; the slope is fitted to every run.";
  o.notes.push_back(note.str());
  return o;
}

} // namespace enduring::validation
