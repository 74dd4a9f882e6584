#include "validation/cases/branches.hpp"

#include "common/hdf5.hpp"

#include <Eigen/Dense>

#include <algorithm>
#include <array>
#include <cmath>
#include <fstream>
#include <future>
#include <sstream>

namespace enduring::validation {

namespace {

constexpr double pi = 3.14159265358979323846;

std::string read_all(const std::filesystem::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string tier_prefix(Tier t) {
  return t == Tier::quick ? "quick_" : "paper_";
}

// The input of a branch of the shared pre-shear.
std::string branch_prm(const std::string& states, const std::string& segments,
                       double sample_interval, bool statistics) {
  std::ostringstream o;
  o << "subsection Particles\n  set Preparation = state\n  set State file = " << states
    << "\nend\nsubsection Schedule\n  set Segments = " << segments << "\nend\n";
  if (!statistics)
    o << "subsection Age statistics\n  set Enabled = false\nend\n";
  o << "subsection Output\n  set Sample interval = " << sample_interval
    << "\n  set VTU = false\nend\n";
  return o.str();
}

} // namespace

std::vector<double> relaxation_rates(Tier tier) {
  return tier == Tier::quick ? std::vector<double>{0.025, 0.05, 0.1, 0.2}
                             : std::vector<double>{0.0125, 0.025, 0.05, 0.1, 0.2};
}

std::vector<int> relaxation_seeds(Tier tier) {
  return tier == Tier::quick ? std::vector<int>{6} : std::vector<int>{6, 7};
}

SharedRun relaxation_rate_run(const CaseContext& ctx, double rate, int seed, double* window_start,
                              double* window_end) {
  const bool quick = ctx.tier == Tier::quick;
  const double transient = quick ? 0.5 : 1.0, window = quick ? 1.0 : 4.0;
  // The first seed's run keeps the name (and the input text) it had before there were several.
  const int first_seed = relaxation_seeds(ctx.tier).front();
  std::ostringstream name;
  name << "rate_" << rate;
  if (seed != first_seed)
    name << "_seed" << seed;
  const double melt = 5.0, start = melt + transient / rate, end = start + window / rate;
  std::ostringstream prm;
  prm << read_all(ctx.case_dir.parent_path() / "06_relaxation_time" /
                  (quick ? "quick.prm" : "paper.prm"))
      << "\n# appended by the driver for gamma_dot = " << rate << "\nsubsection Schedule\n"
      << "  set Segments = ";
  if (rate == 0.2)
    prm << "steady(rate=0.2, duration=" << end << ")\n";
  else
    prm << "steady(rate=0.2, duration=" << melt << "); steady(rate=" << rate
        << ", duration=" << end - melt << ")\n";
  prm << "end\nsubsection Age statistics\n  set Window start = " << start
      << "\n  set Tail start = " << 0.2 / rate << "\n  set Sampling interval = " << 0.001 / rate
      << "\nend\n";
  if (seed != first_seed)
    prm << "subsection Particles\n  set Seed = " << seed << "\nend\n";
  const auto file = ctx.work_dir / (name.str() + ".prm");
  std::ofstream(file) << prm.str();
  if (window_start)
    *window_start = start;
  if (window_end)
    *window_end = end;
  return shared_dem_run(ctx, "relaxation_" + tier_prefix(ctx.tier) + name.str(), file, 1);
}

double stop_duration(Tier tier) {
  return tier == Tier::quick ? 3.0 : 5.0;
}

SharedRun shear_stop_run(const CaseContext& ctx, const Preshear& pre) {
  std::ostringstream seg;
  seg << "stop(duration=" << stop_duration(ctx.tier) << ")";
  const auto prm = ctx.work_dir / "stop.prm";
  std::ofstream(prm) << branch_prm(state_list(pre), seg.str(), 0.01, true);
  return shared_dem_run(ctx, "stop_" + to_string(ctx.tier), prm, pre.size());
}

double stop_window(Tier tier) {
  return tier == Tier::quick ? 6.0 : 20.0;
}

StopMetrics stop_metrics(const std::vector<StressSample>& samples, double t_stop, double t_end,
                         double window) {
  auto mean_over = [&](double a, double b, auto value) {
    double s = 0.0;
    int n = 0;
    for (const auto& x : samples)
      if (x.time >= a && x.time < b)
        s += value(x), ++n;
    return s / n;
  };
  auto sxz = [](const StressSample& x) { return 0.5 * (x.total()(0, 2) + x.total()(2, 0)); };
  // The fast drop at the stop (the paper: "within about 0.2 time units") is measured from the
  // stress just before the stop, the mean over its last 0.1 time units; the steady state
  // fluctuates by 30% over a few time units, so the mean of the whole last fifth would mix
  // the drop with where the fluctuation happened to be (reported too, as *_window).
  const double before_a = t_stop - (window > 0.0 ? window : 0.2 * t_stop),
               just_before = t_stop - 0.1;
  const double before = mean_over(just_before, t_stop, sxz);
  const double after = mean_over(t_stop + 0.5, t_end + 1e-9, sxz);
  StopMetrics m{};
  m.shear_drop = 1.0 - after / before;
  m.shear_drop_window = 1.0 - after / mean_over(before_a, t_stop, sxz);
  m.normal_drop = m.normal_drop_window = 0.0;
  for (int i = 0; i < 3; ++i) {
    auto sii = [i](const StressSample& x) { return x.total()(i, i); };
    const double a = mean_over(t_stop + 0.5, t_end + 1e-9, sii);
    m.normal_drop = std::max(m.normal_drop, 1.0 - a / mean_over(just_before, t_stop, sii));
    m.normal_drop_window =
        std::max(m.normal_drop_window, 1.0 - a / mean_over(before_a, t_stop, sii));
  }
  // The drop time: first sample after the stop within 10% of the drop from the plateau.
  m.drop_time = t_end - t_stop;
  for (const auto& x : samples)
    if (x.time >= t_stop && std::abs(sxz(x) - after) <= 0.1 * std::abs(before - after)) {
      m.drop_time = x.time - t_stop;
      break;
    }
  const double window_mean = mean_over(before_a, t_stop, sxz);
  double var = 0.0;
  int n = 0;
  for (const auto& x : samples)
    if (x.time >= before_a && x.time < t_stop)
      var += (sxz(x) - window_mean) * (sxz(x) - window_mean), ++n;
  const double fluctuation = std::sqrt(var / n);
  m.plateau_change = std::abs(mean_over(t_end - 1.0, t_end + 1e-9, sxz) -
                              mean_over(t_stop + 0.5, t_stop + 1.5, sxz)) /
                     fluctuation;
  return m;
}

std::vector<OscillationPlan> oscillation_plans() {
  return {{1e-4, 20}, {1e-3, 20}, {3e-3, 20}, {1e-2, 20}, {1e-1, 10}};
}

std::string period_tag(double period) {
  std::ostringstream o;
  o << period;
  return o.str();
}

SharedRun oscillation_run(const CaseContext& ctx, const Preshear& pre, const OscillationPlan& p) {
  const std::string tag = period_tag(p.period);
  std::ostringstream seg;
  seg << "oscillate(amplitude=" << oscillation_amplitude << ", period=" << p.period
      << ", cycles=" << p.cycles << ")";
  const auto prm = ctx.work_dir / ("osc_" + tag + ".prm");
  std::ofstream(prm) << branch_prm(state_list(pre), seg.str(), p.period / 50, false);
  return shared_dem_run(ctx, "oscillation_" + to_string(ctx.tier) + "_T" + tag, prm, pre.size());
}

std::vector<Cycle> lock_in(const std::vector<StressSample>& samples, double t0, double period,
                           double g0, int cycles) {
  const double w = 2 * pi / period, gamma0 = g0 / w;
  std::vector<Cycle> out;
  for (int c = 1; c < cycles; ++c) {
    const double a = c * period, b = (c + 1) * period, tm = 0.5 * (a + b);
    std::vector<std::array<double, 5>> rows;
    for (const auto& s : samples) {
      const double t = s.time - t0;
      if (t >= a - 1e-12 * period && t < b - 1e-9 * period) {
        const Mat3 x = s.total();
        rows.push_back(
            {1.0, (t - tm) / period, std::sin(w * t), std::cos(w * t), 0.5 * (x(0, 2) + x(2, 0))});
      }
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

double lag_net_of_viscous(double g_storage, double g_loss, double eta, double omega) {
  return std::atan2(g_loss - eta * omega, g_storage);
}

Measurement mean_of(const std::vector<Cycle>& cs, double Cycle::*field) {
  std::vector<double> v;
  for (const auto& c : cs)
    v.push_back(c.*field);
  return replica_mean(v);
}

KickPlan kick_plan(Tier tier) {
  // The kicks (paper Sec. IV's environmental perturbations): an impulse of amplitude x m on one
  // random particle and the opposite on another, kick_rate per particle per unit time, from
  // t_b = 0.5 after the stop (after the fast drop of case 07, about 0.06 time units). The paper
  // tier stops for 50 time units (ln(t/t_b) up to 4.6 against the quick tier's 3.0), on every
  // branch kicked and unkicked: 2 x 8 x 50 time units of 1372 spheres, the largest DEM share of
  // that tier.
  return {0.3, 1.0, 0.5, tier == Tier::quick ? 10.0 : 50.0};
}

SlowRuns slow_relaxation_runs(const CaseContext& ctx, const Preshear& pre) {
  const KickPlan k = kick_plan(ctx.tier);
  std::ostringstream kicked, still;
  kicked << "stop(duration=" << k.t_b << "); perturb(amplitude=" << k.amplitude
         << ", kick_rate=" << k.kick_rate << ", duration=" << k.duration - k.t_b << ")";
  still << "stop(duration=" << k.duration << ")";
  // The contact-age statistics over the kicks, [t_b, end] (the control over the same window):
  // breaks by age and exposure give Eq. 24's c_p (coupling/perturbed.hpp).
  std::ostringstream window;
  window << "subsection Age statistics\n  set Window start = " << k.t_b << "\nend\n";
  std::ofstream(ctx.work_dir / "kicked.prm")
      << branch_prm(state_list(pre), kicked.str(), 0.01, true) << window.str();
  std::ofstream(ctx.work_dir / "still.prm")
      << branch_prm(state_list(pre), still.str(), 0.01, true) << window.str();
  SlowRuns r;
  r.kicked =
      shared_dem_run(ctx, "kicked_" + to_string(ctx.tier), ctx.work_dir / "kicked.prm", pre.size());
  r.still =
      shared_dem_run(ctx, "still_" + to_string(ctx.tier), ctx.work_dir / "still.prm", pre.size());
  return r;
}

namespace {

Eigen::VectorXd least_squares(const Eigen::MatrixXd& A, const Eigen::VectorXd& y,
                              Eigen::VectorXd* error = nullptr) {
  const Eigen::VectorXd p = A.colPivHouseholderQr().solve(y);
  if (error) {
    const double dof = double(A.rows() - A.cols());
    const double s2 = (A * p - y).squaredNorm() / dof;
    // Naive (uncorrelated-residual) errors.
    *error = ((A.transpose() * A).inverse().diagonal() * s2).cwiseSqrt();
  }
  return p;
}

} // namespace

RelaxationFits relaxation_fits(const std::vector<double>& t, const std::vector<double>& s,
                               double t_b) {
  const Eigen::Index n = Eigen::Index(t.size());
  Eigen::MatrixXd A1(n, 2), A2(n, 3);
  Eigen::VectorXd ls(n), lin(n);
  double x_last = 0.0;
  for (Eigen::Index i = 0; i < n; ++i) {
    const double x = std::log(t[std::size_t(i)] / t_b);
    A1(i, 0) = A2(i, 0) = 1.0;
    A1(i, 1) = A2(i, 1) = x;
    A2(i, 2) = x * x;
    ls(i) = std::log(s[std::size_t(i)]);
    lin(i) = s[std::size_t(i)];
    x_last = x;
  }
  RelaxationFits r;
  const Eigen::VectorXd p = least_squares(A1, ls);
  r.c_l = -p(1);
  const Eigen::VectorXd q = least_squares(A1, lin);
  r.c_log = -q(1) / q(0);
  Eigen::VectorXd err;
  const Eigen::VectorXd c = least_squares(A2, ls, &err);
  r.curvature = c(2);
  r.curvature_error = err(2);
  r.rms_power = std::sqrt((A1 * p - ls).squaredNorm() / double(n));
  r.rms_log = std::sqrt((A1 * q - lin).squaredNorm() / double(n)) / q(0);
  r.x_max = x_last;
  r.decay = 1.0 - (A1 * q)(n - 1) / q(0); // relative decay of the fitted logarithmic line
  return r;
}

} // namespace enduring::validation
