#include "coupling/perturbed.hpp"

#include "common/error.hpp"
#include "common/hdf5.hpp"
#include "common/schedule.hpp"
#include "common/stress.hpp"
#include "coupling/fit.hpp"

#include <Eigen/Dense>

#include <cmath>
#include <limits>
#include <sstream>

namespace enduring::law {

namespace {

std::string show(double v) {
  std::ostringstream o;
  o.precision(6);
  o << v;
  return o.str();
}

/// Pearson chi^2 of counts B_k against means mu_k.
double pearson(const std::vector<HazardBin>& bins, const std::vector<double>& mu) {
  double c = 0.0;
  for (std::size_t k = 0; k < bins.size(); ++k)
    if (mu[k] > 0.0)
      c += (bins[k].breaks - mu[k]) * (bins[k].breaks - mu[k]) / mu[k];
  return c;
}

} // namespace

HazardFit fit_hazard(const std::vector<double>& edges, const std::vector<double>& breaks,
                     const std::vector<double>& exposure, double a_min) {
  if (edges.size() != breaks.size() + 1 || breaks.size() != exposure.size())
    throw InputError("hazard fit: " + std::to_string(edges.size()) + " edges for " +
                     std::to_string(breaks.size()) + " bins of breaks and " +
                     std::to_string(exposure.size()) + " of exposure");
  HazardFit f;
  // The exposure's age density inside bin k, e(a) ~ a^beta_k, beta_k the log-log slope of the
  // mean densities E/width of its neighbours (one-sided at the ends; 0 without any): then
  // <1/a>_k = int a^(beta-1) / int a^beta over the bin, exact for a local power law.
  const std::size_t K = breaks.size();
  auto closed = [&](std::size_t k) {
    return k < K && edges[k] > 0.0 && std::isfinite(edges[k + 1]) && exposure[k] > 0.0;
  };
  auto log_mid = [&](std::size_t k) { return 0.5 * std::log(edges[k] * edges[k + 1]); };
  auto log_density = [&](std::size_t k) {
    return std::log(exposure[k] / (edges[k + 1] - edges[k]));
  };
  auto power_integral = [](double lo, double hi, double s) {
    return std::abs(s + 1.0) < 1e-9 ? std::log(hi / lo)
                                    : (std::pow(hi, s + 1.0) - std::pow(lo, s + 1.0)) / (s + 1.0);
  };
  for (std::size_t k = 0; k < K; ++k) {
    const double lo = edges[k], hi = edges[k + 1];
    if (lo < a_min || !closed(k))
      continue;
    const std::size_t left = k > 0 && closed(k - 1) ? k - 1 : k;
    const std::size_t right = closed(k + 1) ? k + 1 : k;
    const double beta =
        left == right ? 0.0
                      : (log_density(right) - log_density(left)) / (log_mid(right) - log_mid(left));
    HazardBin b;
    b.lo = lo;
    b.hi = hi;
    b.a_eff = power_integral(lo, hi, beta) / power_integral(lo, hi, beta - 1.0);
    b.breaks = breaks[k];
    b.exposure = exposure[k];
    b.rate = b.breaks / b.exposure;
    b.rate_error = std::sqrt(std::max(b.breaks, 1.0)) / b.exposure;
    f.bins.push_back(b);
    f.total_breaks += b.breaks;
  }
  int with_breaks = 0;
  for (const auto& b : f.bins)
    with_breaks += b.breaks > 0.0;
  if (with_breaks < 2)
    throw InputError("hazard fit: ages >= " + show(a_min),
                     std::to_string(with_breaks) + " bins with breaks",
                     "at least two closed age bins with breaks (a longer perturbed window, more "
                     "kicks or a smaller minimum age)");
  const std::size_t n = f.bins.size();

  // Eq. 24, h = c_p / a: the Poisson likelihood's maximum is closed form.
  double exposure_over_a = 0.0, exposure_total = 0.0;
  for (const auto& b : f.bins) {
    exposure_over_a += b.exposure / b.a_eff;
    exposure_total += b.exposure;
  }
  f.c_p = f.total_breaks / exposure_over_a;
  f.c_p_error = f.c_p / std::sqrt(std::max(f.total_breaks, 1.0));
  std::vector<double> mu(n);
  for (std::size_t k = 0; k < n; ++k)
    mu[k] = f.c_p * f.bins[k].exposure / f.bins[k].a_eff;
  f.chi2_c_p = pearson(f.bins, mu);
  f.dof_c_p = int(n) - 1;

  // Age-independent rate.
  f.constant_rate = f.total_breaks / exposure_total;
  for (std::size_t k = 0; k < n; ++k)
    mu[k] = f.constant_rate * f.bins[k].exposure;
  f.chi2_constant = pearson(f.bins, mu);
  f.dof_constant = int(n) - 1;

  // h = A a^-alpha: Newton on the Poisson log-likelihood in (ln A, alpha), from alpha = 1.
  // With x = ln a_eff, mu_k = E_k exp(t0 - alpha x_k); the likelihood is concave in
  // (t0, alpha), so Newton from the closed-form alpha = 1 point converges.
  Eigen::Vector2d th(std::log(f.c_p), 1.0);
  Eigen::Matrix2d info = Eigen::Matrix2d::Zero();
  for (int it = 0; it < 100; ++it) {
    Eigen::Vector2d g = Eigen::Vector2d::Zero();
    info.setZero();
    for (std::size_t k = 0; k < n; ++k) {
      const double x = std::log(f.bins[k].a_eff);
      const double m = f.bins[k].exposure * std::exp(th(0) - th(1) * x);
      const Eigen::Vector2d d(1.0, -x);
      g += (f.bins[k].breaks - m) * d;
      info += m * d * d.transpose();
    }
    const Eigen::Vector2d step = info.ldlt().solve(g);
    th += step;
    if (step.norm() < 1e-12 * (1.0 + th.norm()))
      break;
  }
  f.exponent = th(1);
  f.exponent_error = std::sqrt(info.inverse()(1, 1));
  for (std::size_t k = 0; k < n; ++k)
    mu[k] = f.bins[k].exposure * std::exp(th(0) - th(1) * std::log(f.bins[k].a_eff));
  f.chi2_power = pearson(f.bins, mu);
  f.dof_power = int(n) - 2;
  return f;
}

PerturbedRest read_perturbed_rest(const std::string& path, double a_min) {
  h5::File file = open_run_file(path);
  require_run_data(file, path,
                   {"age_statistics/spectrum/breaks", "age_statistics/spectrum/exposure",
                    "age_statistics/age_partition/edges", "stress/time", "stress/contact",
                    "stress/kinetic"},
                   "enduring fit --perturbed needs an `enduring dem` run that stops and then "
                   "kicks, with Age statistics/Enabled = true over the kicks");
  const Schedule sched = Schedule::parse(file.open_group("constants").attr_string("schedule"));
  std::size_t seg = sched.segments().size();
  for (std::size_t i = 1; i < sched.segments().size(); ++i)
    if (sched.segments()[i].kind == SegmentKind::perturb &&
        sched.segments()[i - 1].kind == SegmentKind::stop) {
      seg = i;
      break;
    }
  if (seg == sched.segments().size())
    throw InputError(path + ": /constants@schedule", sched.to_string(),
                     "a stop followed by a perturb segment (enduring fit --perturbed)");
  PerturbedRest r;
  r.t_s = sched.start_of(seg - 1);
  r.t_b = sched.start_of(seg);
  r.t_end = r.t_b + sched.segments()[seg].duration;
  const h5::Location g = file.open_group("age_statistics");
  r.hazard = fit_hazard(g.read<double>("age_partition/edges"), g.read<double>("spectrum/breaks"),
                        g.read<double>("spectrum/exposure"), a_min);

  // Eq. 28 over the perturb segment: ln sigma_xz = A - c_l ln((t - t_s)/(t_b - t_s)).
  std::vector<double> x, y;
  for (const StressSample& q : read_stress_series(file)) {
    if (q.time < r.t_b - 1e-9 || q.time > r.t_end + 1e-9)
      continue;
    const Mat3 m = q.total();
    const double s = 0.5 * (m(0, 2) + m(2, 0));
    if (!(s > 0.0))
      continue;
    x.push_back(std::log((q.time - r.t_s) / (r.t_b - r.t_s)));
    y.push_back(std::log(s));
  }
  if (x.size() < 3)
    throw InputError(path + ": /stress", std::to_string(x.size()) + " positive samples of sigma_xz",
                     "at least 3 in the perturb segment");
  Eigen::MatrixXd A(Eigen::Index(x.size()), 2);
  Eigen::VectorXd b(Eigen::Index(x.size()));
  for (std::size_t i = 0; i < x.size(); ++i) {
    A(Eigen::Index(i), 0) = 1.0;
    A(Eigen::Index(i), 1) = x[i];
    b(Eigen::Index(i)) = y[i];
  }
  const Eigen::Vector2d p = A.colPivHouseholderQr().solve(b);
  const double dof = double(x.size()) - 2.0;
  const double s2 = (A * p - b).squaredNorm() / std::max(dof, 1.0);
  r.c_l = -p(1);
  r.c_l_error = std::sqrt((A.transpose() * A).inverse()(1, 1) * s2);
  r.c_f = r.hazard.c_p - r.c_l;
  r.c_f_error = std::hypot(r.hazard.c_p_error, r.c_l_error);
  return r;
}

std::string perturbed_rest_summary(const PerturbedRest& r, const std::string& path) {
  std::ostringstream o;
  o.precision(4);
  o << "measured at perturbed rest (" << path << "): c_p = " << r.hazard.c_p << " +- "
    << r.hazard.c_p_error << " from " << r.hazard.total_breaks
    << " breaks at ages >= " << (r.hazard.bins.empty() ? 0.0 : r.hazard.bins.front().lo)
    << " (Eq. 24), c_l = " << r.c_l << " +- " << r.c_l_error
    << " from the stress decay (Eq. 28), c_f = c_p - c_l = " << r.c_f << " +- " << r.c_f_error;
  return o.str();
}

std::string perturbed_rest_report(const PerturbedRest& r) {
  const HazardFit& h = r.hazard;
  std::ostringstream o;
  o.precision(4);
  o << "  perturbed rest (stop at t = " << r.t_s << ", kicks over [" << r.t_b << ", " << r.t_end
    << "]):\n";
  o << "    age bin        a_eff   breaks   h a_eff (Eq. 24: = c_p)\n";
  for (const HazardBin& b : h.bins)
    o << "    [" << b.lo << ", " << b.hi << ")  " << b.a_eff << "  " << b.breaks << "  "
      << b.rate * b.a_eff << " +- " << b.rate_error * b.a_eff << "\n";
  o << "    h = c_p/a (Eq. 24): c_p = " << h.c_p << " +- " << h.c_p_error << ", chi2/dof "
    << h.chi2_c_p << "/" << h.dof_c_p << "\n";
  o << "    h = A a^-alpha: alpha = " << h.exponent << " +- " << h.exponent_error
    << " (Eq. 24: 1), chi2/dof " << h.chi2_power << "/" << h.dof_power << "\n";
  o << "    h = const (age-independent): " << h.constant_rate << ", chi2/dof " << h.chi2_constant
    << "/" << h.dof_constant << "\n";
  o << "    stress decay (Eq. 28): c_l = " << r.c_l << " +- " << r.c_l_error
    << " (regression error, samples as independent); c_f = c_p - c_l = " << r.c_f << " +- "
    << r.c_f_error << "\n";
  return o.str();
}

} // namespace enduring::law
