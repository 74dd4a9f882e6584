// The steady-state comparison of formation and breakage rates (Fig. 7) on synthetic series.
#include "dem/stats/rate_balance.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <random>

namespace enduring::dem::stats {
namespace {

/// Rates sharing a slow fluctuation s(t) = 0.4 + 0.1 sin(t) plus independent noise of standard
/// deviation 0.05 each; breakage offset by `offset`. Row 0 has no interval (rates 0).
struct Series {
  std::vector<double> time, formation, breakage;
  Series(double offset, std::uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> noise(0.0, 0.05);
    for (int i = 0; i <= 20000; ++i) {
      const double t = 0.05 * i, s = 0.4 + 0.1 * std::sin(t);
      time.push_back(t);
      formation.push_back(i ? s + noise(rng) : 0.0);
      breakage.push_back(i ? s + offset + noise(rng) : 0.0);
    }
  }
};

TEST(RateBalance, SteadyRatesAgreeAndTheirFluctuationsCorrelate) {
  const Series s(0.0, 5);
  const RateBalance r = rate_balance(s.time, s.formation, s.breakage, 100.0, 1000.0, 10);
  std::cout << "difference " << r.difference.value << " +- " << r.difference.error
            << ", correlation " << r.correlation.value << " +- " << r.correlation.error << "\n";
  EXPECT_EQ(r.rows, 18000u);
  EXPECT_LT(std::abs(r.difference.value), 4.0 * r.difference.error);
  EXPECT_NEAR(r.formation.value, 0.4, 4.0 * r.formation.error + 1e-3);
  // var(s) / (var(s) + var(noise)) = 0.005 / 0.0075.
  EXPECT_NEAR(r.correlation.value, 2.0 / 3.0, 4.0 * r.correlation.error);
}

TEST(RateBalance, AnOffsetIsDetected) {
  const Series s(0.01, 6);
  const RateBalance r = rate_balance(s.time, s.formation, s.breakage, 100.0, 1000.0, 10);
  EXPECT_NEAR(r.difference.value, -0.01, 4.0 * r.difference.error);
  EXPECT_GT(std::abs(r.difference.value), 8.0 * r.difference.error);
}

} // namespace
} // namespace enduring::dem::stats
