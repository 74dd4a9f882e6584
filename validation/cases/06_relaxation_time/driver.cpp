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
  Measurement tau, tau_hazard, c_s;
  double pressure = 0, inertial = 0;
};

RatePoint run_rate(const CaseContext& ctx, double rate) {
  double start = 0, end = 0;
  const SharedRun r = relaxation_rate_run(ctx, rate, &start, &end);
  std::ostringstream name;
  name << "rate_" << rate;
  RatePoint p;
  p.rate = rate;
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

} // namespace

CaseOutput run_relaxation_time(const CaseContext& ctx) {
  const bool quick = ctx.tier == Tier::quick;
  const std::vector<double> rates = relaxation_rates(ctx.tier);
  const double transient = quick ? 0.5 : 1.0, window = quick ? 1.0 : 4.0;
  // Single-rank runs on two lanes (the machine's two cores): the longest runs first, each to
  // the lane with less simulated time so far (the slowest rate alone is about as long as all
  // the others, so pairing them in order would leave one core idle for most of the case).
  std::vector<RatePoint> pts(rates.size());
  std::vector<std::size_t> order(rates.size());
  for (std::size_t i = 0; i < order.size(); ++i)
    order[i] = i;
  auto length = [&](std::size_t i) { return (transient + window) / rates[i]; };
  std::sort(order.begin(), order.end(),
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
      pts[i] = run_rate(ctx, rates[i]);
  };
  auto other = std::async(std::launch::async, run_lane, 1);
  run_lane(0);
  other.get();
  CaseOutput o;
  std::vector<double> x, y, e;
  std::vector<std::vector<double>> rows;
  for (const auto& p : pts) {
    std::ostringstream k;
    k << p.rate;
    o.values["tau_g_rate_" + k.str()] = p.tau;
    o.values["tau_hazard_rate_" + k.str()] = p.tau_hazard;
    o.values["c_s_rate_" + k.str()] = p.c_s;
    o.values["inertial_number_rate_" + k.str()] = {p.inertial, 0};
    o.values["pressure_rate_" + k.str()] = {p.pressure, 0};
    x.push_back(std::log(p.rate));
    y.push_back(std::log(p.tau.value));
    e.push_back(p.tau.error / p.tau.value);
    rows.push_back({p.rate, p.tau.value, p.tau.error, p.tau_hazard.value, p.tau_hazard.error,
                    p.c_s.value, p.c_s.error, p.inertial, p.pressure});
  }
  const LineFit l = fit_line(x, y, e);
  o.values["slope_dlntau_dlnrate"] = {l.slope, l.slope_error};
  o.values["slope_fit_chi2_z"] = {chi2_z(l.chi2, l.dof), 0};
  o.values["c_s_fit_at_rate_0.1"] = {std::exp(l.intercept + l.slope * std::log(0.1)) * 0.1, 0};
  write_csv(ctx.work_dir / "rates.csv",
            "rate,tau_g,tau_g_err,tau_hazard,tau_hazard_err,c_s,c_s_err,I,p", rows);
  std::ostringstream note;
  note
      << (quick ? "500" : "1372") << " spheres per rate, one run each; window strain " << window
      << " after a strain of " << transient
      << " at the rate; tau_g from the maximum-likelihood fit of P_g beyond Tail start = 0.2/rate, "
         "errors from the window's time blocks.";
  o.notes.push_back(note.str());
  return o;
}

} // namespace enduring::validation
