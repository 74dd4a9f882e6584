#include "dem/stats/jackknife.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>

namespace enduring::dem::stats {

namespace {

/// Standard normal quantile by bisection on erfc (to round-off).
double normal_quantile(double p) {
  double lo = -40.0, hi = 40.0;
  for (int it = 0; it < 200 && hi - lo > 1e-15; ++it) {
    const double mid = 0.5 * (lo + hi);
    (0.5 * std::erfc(-mid / std::sqrt(2.0)) < p ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

} // namespace

double student_t_quantile(double p, int dof) {
  if (!(p > 0.0 && p < 1.0) || dof < 1)
    throw std::invalid_argument("student_t_quantile: p must be in (0,1) and dof >= 1");
  if (dof == 1)
    return std::tan(M_PI * (p - 0.5));
  if (dof == 2)
    return (2.0 * p - 1.0) / std::sqrt(2.0 * p * (1.0 - p));
  const double x = normal_quantile(p), x2 = x * x, v = dof;
  const double g1 = (x2 + 1.0) * x / 4.0;
  const double g2 = ((5.0 * x2 + 16.0) * x2 + 3.0) * x / 96.0;
  const double g3 = (((3.0 * x2 + 19.0) * x2 + 17.0) * x2 - 15.0) * x / 384.0;
  const double g4 =
      ((((79.0 * x2 + 776.0) * x2 + 1482.0) * x2 - 1920.0) * x2 - 945.0) * x / 92160.0;
  return x + g1 / v + g2 / (v * v) + g3 / (v * v * v) + g4 / (v * v * v * v);
}

std::vector<double>
jackknife_errors(const std::vector<std::vector<double>>& blocks,
                 const std::function<std::vector<double>(const std::vector<double>&)>& f) {
  const std::size_t nb = blocks.size();
  if (nb == 0)
    return {};
  std::vector<double> total(blocks[0].size(), 0.0);
  for (const auto& b : blocks)
    for (std::size_t i = 0; i < total.size(); ++i)
      total[i] += b[i];
  const std::size_t m = f(total).size();
  std::vector<double> err(m, std::numeric_limits<double>::quiet_NaN());
  if (nb < 2)
    return err;
  std::vector<std::vector<double>> loo(nb);
  for (std::size_t b = 0; b < nb; ++b) {
    std::vector<double> rest = total;
    for (std::size_t i = 0; i < rest.size(); ++i)
      rest[i] -= blocks[b][i];
    loo[b] = f(rest);
  }
  for (std::size_t k = 0; k < m; ++k) {
    double mean = 0.0;
    for (std::size_t b = 0; b < nb; ++b)
      mean += loo[b][k];
    mean /= double(nb);
    double ss = 0.0;
    for (std::size_t b = 0; b < nb; ++b)
      ss += (loo[b][k] - mean) * (loo[b][k] - mean);
    err[k] = std::sqrt(double(nb - 1) / double(nb) * ss);
  }
  return err;
}

} // namespace enduring::dem::stats
