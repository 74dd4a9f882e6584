// Polydisperse preparation (issue 3: per-particle radii and masses may differ): radii drawn
// from the size distribution, masses from a constant density, random placement at theta_p
// counting the actual sphere volumes.
#include "common/error.hpp"
#include "common/units.hpp"
#include "dem/prepare.hpp"
#include "dem/simulation.hpp"
#include "helpers.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

namespace enduring::dem {
namespace {

struct Moments {
  double mean = 0.0, sd = 0.0;
};

Moments moments(const std::vector<double>& x) {
  Moments m;
  for (double v : x)
    m.mean += v;
  m.mean /= double(x.size());
  for (double v : x)
    m.sd += (v - m.mean) * (v - m.mean);
  m.sd = std::sqrt(m.sd / double(x.size() - 1));
  return m;
}

using test::min_gap;

RadiusDistribution distribution(RadiusDistribution::Kind kind, double radius, double spread) {
  RadiusDistribution d;
  d.kind = kind;
  d.radius = radius;
  d.spread = spread;
  return d;
}

constexpr std::size_t draws = 100000;

// Uniform in [R(1-s), R(1+s)]: mean R, standard deviation sigma = R s/sqrt 3. With N draws the
// sample mean has standard error sigma/sqrt N and the sample standard deviation sigma
// sqrt((kappa - 1)/(4 N)) with the uniform kurtosis kappa = 9/5, i.e. sigma sqrt(0.2/N).
// Tolerance: 5 standard errors (the draws are deterministic for the seed; 5 sigma keeps the
// test meaningful for any seed: a wrong spread of even 1% would show at N = 1e5).
TEST(Polydisperse, UniformRadiiHaveTheRequestedMoments) {
  const double R = 1.5, s = 0.4;
  const auto d = distribution(RadiusDistribution::Kind::uniform, R, s);
  const std::vector<double> r = draw_radii(draws, d, 11);
  ASSERT_EQ(r.size(), draws);
  EXPECT_DOUBLE_EQ(d.min(), R * (1 - s));
  EXPECT_DOUBLE_EQ(d.max(), R * (1 + s));
  for (double x : r) {
    ASSERT_GE(x, d.min());
    ASSERT_LE(x, d.max());
  }
  const double sigma = R * s / std::sqrt(3.0);
  const Moments m = moments(r);
  EXPECT_NEAR(m.mean, R, 5.0 * sigma / std::sqrt(double(draws)));
  EXPECT_NEAR(m.sd, sigma, 5.0 * sigma * std::sqrt(0.2 / double(draws)));
  EXPECT_EQ(r, draw_radii(draws, d, 11)); // deterministic for a seed
  EXPECT_NE(r, draw_radii(draws, d, 12));
}

// Lognormal: z = ln(r/R)/sigma standard normal truncated at |z| <= 3, so ln(r/R) has mean 0
// and standard deviation sigma sqrt(v), v = 1 - 2 c phi(c)/(1 - 2 Phi(-c)) = 0.97334 at c = 3
// (the truncated normal's variance). Standard errors: sigma_t/sqrt N for the mean,
// sigma_t/sqrt(2 N) for the standard deviation (kurtosis ~ 3); tolerance 5 of them. The median
// of r is R (symmetric z).
TEST(Polydisperse, LognormalRadiiHaveTheRequestedMoments) {
  const double R = 2.0, sigma = 0.3, c = RadiusDistribution::lognormal_cut;
  const auto d = distribution(RadiusDistribution::Kind::lognormal, R, sigma);
  const std::vector<double> r = draw_radii(draws, d, 5);
  EXPECT_DOUBLE_EQ(d.min(), R * std::exp(-c * sigma));
  EXPECT_DOUBLE_EQ(d.max(), R * std::exp(c * sigma));
  std::vector<double> log_r;
  for (double x : r) {
    ASSERT_GE(x, d.min());
    ASSERT_LE(x, d.max());
    log_r.push_back(std::log(x / R));
  }
  const double phi = std::exp(-0.5 * c * c) / std::sqrt(2.0 * units::pi);
  const double tail = std::erfc(c / std::sqrt(2.0)); // 2 Phi(-c)
  const double sigma_t = sigma * std::sqrt(1.0 - 2.0 * c * phi / (1.0 - tail));
  const Moments m = moments(log_r);
  const double n = double(draws);
  EXPECT_NEAR(m.mean, 0.0, 5.0 * sigma_t / std::sqrt(n));
  EXPECT_NEAR(m.sd, sigma_t, 5.0 * sigma_t / std::sqrt(2.0 * n));
  std::vector<double> sorted = r;
  std::nth_element(sorted.begin(), sorted.begin() + long(draws / 2), sorted.end());
  // Median: standard error sqrt(pi/2) sigma_t R / sqrt N for ln r, times R for r.
  EXPECT_NEAR(sorted[draws / 2], R, 5.0 * std::sqrt(units::pi / 2.0) * sigma_t * R / std::sqrt(n));
}

TEST(Polydisperse, ZeroSpreadIsMonodisperseAndBadSpreadsAreRefused) {
  for (auto kind : {RadiusDistribution::Kind::mono, RadiusDistribution::Kind::uniform,
                    RadiusDistribution::Kind::lognormal}) {
    const auto d = distribution(kind, 1.25, 0.0);
    EXPECT_TRUE(d.monodisperse());
    EXPECT_EQ(draw_radii(50, d, 3), std::vector<double>(50, 1.25));
    EXPECT_EQ(d.min(), 1.25);
    EXPECT_EQ(d.max(), 1.25);
  }
  EXPECT_THROW(draw_radii(5, distribution(RadiusDistribution::Kind::uniform, 1, 0.95), 1),
               InputError);
  EXPECT_THROW(draw_radii(5, distribution(RadiusDistribution::Kind::lognormal, 1, 0.6), 1),
               InputError);
  EXPECT_THROW(draw_radii(5, distribution(RadiusDistribution::Kind::uniform, 1, -0.1), 1),
               InputError);
  EXPECT_THROW(parse_radius_distribution("gamma", "Particles/Radius distribution"), InputError);
  EXPECT_EQ(parse_radius_distribution("lognormal", "k"), RadiusDistribution::Kind::lognormal);
}

// Constant density: m = m_R (r/R)^3, I = 2/5 m r^2, and the placed spheres keep their own radius
// and mass in input order.
TEST(Polydisperse, MassesAndInertiaFollowTheDensity) {
  const double R = 1.0, m_R = 1.0;
  const auto d = distribution(RadiusDistribution::Kind::uniform, R, 0.5);
  const std::vector<double> r = draw_radii(300, d, 9);
  const std::vector<double> m = constant_density_masses(r, R, m_R);
  for (std::size_t i = 0; i < r.size(); ++i)
    EXPECT_NEAR(m[i] / std::pow(r[i] / R, 3), m_R, 1e-14);
  EXPECT_EQ(constant_density_masses({2.0}, 2.0, 7.5)[0], 7.5); // radius R: mass m_R exactly
  EXPECT_NEAR(constant_density_masses({1.0}, 2.0, 8.0)[0], 1.0, 1e-15);
  const System s = random_placement(r, m, 0.5, 4);
  ASSERT_EQ(s.size(), r.size());
  for (std::size_t i = 0; i < s.size(); ++i) {
    EXPECT_EQ(s.radius[i], r[i]);
    EXPECT_EQ(s.mass[i], m[i]);
    EXPECT_NEAR(s.inertia[i], 0.4 * m[i] * r[i] * r[i], 1e-15 * s.inertia[i]);
  }
}

// The placed packing reaches theta_p counting the actual sphere volumes, with no overlap (the
// same bound as the monodisperse test: every gap positive) and no contact at t = 0.
TEST(Polydisperse, RandomPlacementReachesVolumeFractionWithoutContacts) {
  for (const auto& d : {distribution(RadiusDistribution::Kind::uniform, 1.0, 0.5),
                        distribution(RadiusDistribution::Kind::lognormal, 1.0, 0.3)}) {
    const std::vector<double> r = draw_radii(400, d, 21);
    const System s = random_placement(r, constant_density_masses(r, 1.0, 1.0), 0.6, 17);
    double volume = 0.0;
    for (double x : r)
      volume += 4.0 / 3.0 * units::pi * x * x * x;
    EXPECT_NEAR(volume / s.box.volume(), 0.6, 1e-12);
    EXPECT_NEAR(s.volume_fraction(), 0.6, 1e-12);
    EXPECT_GT(min_gap(s), 0.0);
    Config cfg;
    const Simulation sim(cfg, s);
    EXPECT_EQ(sim.observables().contacts, 0u);
  }
}

TEST(Polydisperse, UnreachableVolumeFractionsAreRefused) {
  const std::vector<double> r =
      draw_radii(50, distribution(RadiusDistribution::Kind::uniform, 1, 0.3), 2);
  const std::vector<double> m = constant_density_masses(r, 1.0, 1.0);
  EXPECT_THROW(random_placement(r, m, 0.63, 1), InputError);
  EXPECT_THROW(random_placement(r, m, 0.0, 1), InputError);
  EXPECT_THROW(random_placement(r, std::vector<double>(49, 1.0), 0.5, 1), InputError);
}

// Equal radii through the polydisperse entry point: bitwise the monodisperse placement (the
// shared algorithm keeps the monodisperse arithmetic).
TEST(Polydisperse, EqualRadiiAreBitwiseTheMonodispersePlacement) {
  const System mono = random_placement(300, 0.6, 17, 1.0, 1.0);
  const System poly =
      random_placement(std::vector<double>(300, 1.0), std::vector<double>(300, 1.0), 0.6, 17);
  EXPECT_EQ(mono.box.length, poly.box.length);
  EXPECT_EQ(mono.position, poly.position);
  EXPECT_EQ(mono.radius, poly.radius);
  EXPECT_EQ(mono.inertia, poly.inertia);
}

} // namespace
} // namespace enduring::dem
