// The paper's dense case at benchmark size (issue 3): 4000 spheres from an FCC lattice at
// theta_p = 0.6, linear model with the paper's constants, gamma_dot = 0.1, dt = 1e-4, two
// threads. Asserts the energy balance over a window and the neighbour list against brute force.
#include "dem/prepare.hpp"
#include "dem/simulation.hpp"
#include "helpers.hpp"

#include <gtest/gtest.h>

namespace enduring::dem {
namespace {

TEST(PaperCase, EnergyBalanceAndNeighboursAtBenchmarkSize) {
  Config cfg;
  cfg.shear = test::steady_shear(0.1);
  cfg.threads = 2;
  System s = fcc_lattice(10, 0.6);
  EXPECT_NEAR(s.box.length.x(), 30.339, 1e-3); // the benchmark's box
  assign_random_velocities(s, 0.1, 2026);
  Simulation sim(cfg, s);
  sim.advance_to(3.0); // strain 0.3
  const Observables a = sim.observables();
  sim.advance_to(6.0); // strain 0.6
  const Observables b = sim.observables();
  const double work = b.ledger.work() - a.ledger.work();
  const double change = b.energy() - a.energy();
  const double dissipated = b.ledger.dissipated() - a.ledger.dissipated();
  std::printf("paper case: contacts %zu, Z = %.3f, sigma_xz = %.4e, p = %.4e, work %.5e, "
              "d(K+U) %.5e, dissipated %.5e, residual %.3e, formed %llu, broken %llu\n",
              b.contacts, b.coordination, b.stress.total()(0, 2), b.stress.pressure(), work, change,
              dissipated, (work - change - dissipated) / work,
              static_cast<unsigned long long>(b.formed), static_cast<unsigned long long>(b.broken));
  ASSERT_GT(work, 0.0);
  EXPECT_LT(std::abs(work - change - dissipated), 1e-3 * work); // the issue: 1 %
  std::size_t overlapping = 0;
  const System& st = sim.system();
  for (std::size_t i = 0; i < st.size(); ++i)
    for (std::size_t j = i + 1; j < st.size(); ++j) {
      const double rs = st.radius[i] + st.radius[j];
      if (st.box.minimum_image(st.position[j] - st.position[i]).squaredNorm() < rs * rs) {
        ++overlapping;
        EXPECT_NE(sim.contacts().find(i, j), nullptr) << i << "-" << j;
      }
    }
  EXPECT_EQ(overlapping, sim.contacts().active());
}

} // namespace
} // namespace enduring::dem
