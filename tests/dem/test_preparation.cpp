// Initial states: FCC lattice and random placement at theta_p without contacts.
#include "common/error.hpp"
#include "dem/prepare.hpp"
#include "dem/simulation.hpp"
#include "helpers.hpp"

#include <gtest/gtest.h>

namespace enduring::dem {
namespace {

using test::min_gap;

TEST(Preparation, FccLatticeAtVolumeFraction) {
  const System s = fcc_lattice(5, 0.6);
  EXPECT_EQ(s.size(), 500u);
  EXPECT_NEAR(s.volume_fraction(), 0.6, 1e-12);
  // Nearest-neighbour distance 2 (0.74048/0.6)^{1/3} = 2.1453 (issue 3, benchmark case).
  EXPECT_NEAR(min_gap(s) + 2.0, 2.0 * std::cbrt(fcc_max_volume_fraction / 0.6), 1e-9);
  EXPECT_NEAR(s.box.length.x(), 5.0 * std::cbrt(16.0 * units::pi / 1.8), 1e-12);
  EXPECT_THROW(fcc_lattice(4, 0.75), InputError);
}

TEST(Preparation, RandomVelocitiesHaveZeroMomentumAndExactRms) {
  System s = fcc_lattice(3, 0.5);
  assign_random_velocities(s, 0.7, 42);
  EXPECT_LT(s.momentum().norm(), 1e-13);
  double m_u2 = 0.0;
  for (std::size_t i = 0; i < s.size(); ++i)
    m_u2 += s.mass[i] * s.velocity[i].squaredNorm();
  EXPECT_NEAR(m_u2 / double(s.size()), 0.49, 1e-12);
  System t = fcc_lattice(3, 0.5);
  assign_random_velocities(t, 0.7, 42);
  EXPECT_EQ(s.velocity, t.velocity);
}

TEST(Preparation, RandomPlacementReachesVolumeFractionWithoutContacts) {
  const System s = random_placement(300, 0.6, 17);
  EXPECT_EQ(s.size(), 300u);
  EXPECT_NEAR(s.volume_fraction(), 0.6, 1e-12);
  EXPECT_GT(min_gap(s), 0.0);
  EXPECT_NEAR(s.inertia[0], 0.4, 1e-15);
  Config cfg;
  const Simulation sim(cfg, s);
  EXPECT_EQ(sim.observables().contacts, 0u);
}

} // namespace
} // namespace enduring::dem
