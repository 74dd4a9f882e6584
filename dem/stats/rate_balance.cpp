#include "dem/stats/rate_balance.hpp"

#include "dem/stats/jackknife.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace enduring::dem::stats {

RateBalance rate_balance(const std::vector<double>& time, const std::vector<double>& formation,
                         const std::vector<double>& breakage, double t0, double t1, int blocks) {
  if (formation.size() != time.size() || breakage.size() != time.size() || !(t1 > t0) || blocks < 1)
    throw std::invalid_argument("rate_balance: series of equal length, t1 > t0, blocks >= 1");
  // Per block: sum w, w f, w b, w f^2, w b^2, w f b.
  std::vector<std::vector<double>> sums(std::size_t(blocks), std::vector<double>(6, 0.0));
  RateBalance r;
  for (std::size_t i = 1; i < time.size(); ++i) {
    const double w = time[i] - time[i - 1];
    if (!(w > 0.0) || time[i - 1] < t0 || time[i] > t1)
      continue;
    const double mid = 0.5 * (time[i] + time[i - 1]);
    const auto b = std::size_t(
        std::clamp(std::floor((mid - t0) / (t1 - t0) * blocks), 0.0, double(blocks - 1)));
    const double f = formation[i], k = breakage[i];
    const double row[6] = {1.0, f, k, f * f, k * k, f * k};
    for (std::size_t j = 0; j < 6; ++j)
      sums[b][j] += w * row[j];
    ++r.rows;
  }
  const auto derive = [](const std::vector<double>& s) {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    if (!(s[0] > 0.0))
      return std::vector<double>{nan, nan, nan, nan};
    const double mf = s[1] / s[0], mb = s[2] / s[0];
    const double vf = s[3] / s[0] - mf * mf, vb = s[4] / s[0] - mb * mb;
    const double c = s[5] / s[0] - mf * mb;
    return std::vector<double>{mf, mb, mf - mb, c / std::sqrt(vf * vb)};
  };
  std::vector<double> total(6, 0.0);
  for (const auto& b : sums)
    for (std::size_t j = 0; j < 6; ++j)
      total[j] += b[j];
  const std::vector<double> v = derive(total), e = jackknife_errors(sums, derive);
  r.formation = {v[0], e[0]};
  r.breakage = {v[1], e[1]};
  r.difference = {v[2], e[2]};
  r.correlation = {v[3], e[3]};
  return r;
}

} // namespace enduring::dem::stats
