// The barostat option (Config::barostat): constant normal stress in z instead of constant
// volume. A sheared dense packing reaches the target sigma_zz within its fluctuations, dilates
// when the target is below the constant-volume stress and compacts when it is above, its energy
// balance closes with the barostat's work, and the box height is part of a bit-identical
// restart.
#include "common/error.hpp"
#include "dem/prepare.hpp"
#include "dem/simulation.hpp"
#include "helpers.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace enduring::dem {
namespace {

using test::steady_shear;

double sigma_zz(const Observables& o) {
  return o.stress.contact(2, 2) + o.stress.kinetic(2, 2);
}

/// Mean of sigma_zz over `steps` steps (sampled every 10) and the standard error of the mean
/// from 10 block means (the samples are correlated; blocks of steps/10 steps are longer than
/// the stress correlation time at gamma_dot = 1).
struct Mean {
  double mean = 0.0, error = 0.0;
};
Mean mean_szz(Simulation& sim, int steps) {
  const int blocks = 10, per = steps / blocks;
  std::vector<double> means;
  for (int b = 0; b < blocks; ++b) {
    double sum = 0.0;
    int n = 0;
    for (int k = 0; k < per; ++k) {
      sim.step();
      if (k % 10 == 0) {
        sum += sigma_zz(sim.observables());
        ++n;
      }
    }
    means.push_back(sum / n);
  }
  Mean m;
  for (double x : means)
    m.mean += x / blocks;
  double var = 0.0;
  for (double x : means)
    var += (x - m.mean) * (x - m.mean) / (blocks - 1);
  m.error = std::sqrt(var / blocks);
  return m;
}

/// 256 spheres from FCC at theta_p = 0.6, sheared at gamma_dot = 1 to a strain of 1 at
/// constant volume.
Simulation sheared_packing() {
  Config cfg;
  cfg.shear = steady_shear(1.0);
  System s = fcc_lattice(4, 0.6);
  assign_random_velocities(s, 1.0, 3, 1.0);
  Simulation sim(cfg, s);
  sim.advance_to(1.0);
  return sim;
}

Config barostat_config(const Simulation& from, double target) {
  Config cfg = from.config();
  cfg.initial_strain = from.strain();
  cfg.shear = steady_shear(1.0);
  cfg.barostat.enabled = true;
  cfg.barostat.target_szz = target;
  cfg.barostat.relaxation_time = 0.2;
  return cfg;
}

TEST(Barostat, ReachesTargetStressAndDilatesOrCompacts) {
  Simulation a = sheared_packing();
  const Mean s0 = mean_szz(a, 5000);
  const double v0 = a.system().box.volume();
  std::printf("constant volume: sigma_zz = %.4g +- %.2g, V = %.6g\n", s0.mean, s0.error, v0);
  ASSERT_LT(s0.mean, 0.0); // compressive

  for (const double factor : {0.5, 2.0}) {
    const double target = factor * s0.mean;
    Simulation b(barostat_config(a, target), a.system());
    const Observables start = b.observables();
    for (int k = 0; k < 10000; ++k) // settle: 1 time unit = 5 tau_b
      b.step();
    const Mean m = mean_szz(b, 10000);
    const Observables end = b.observables();
    const double v = b.system().box.volume();
    std::printf("target %.4g: sigma_zz = %.4g +- %.2g, V/V0 = %.5f, L_x = %.6g, L_z = %.6g\n",
                target, m.mean, m.error, v / v0, b.system().box.length.x(),
                b.system().box.length.z());
    // Within its fluctuations: four standard errors of the mean, or 5 % of the target where
    // the block estimate is unluckily small.
    EXPECT_NEAR(m.mean, target, std::max(4.0 * m.error, 0.05 * std::abs(target)));
    // Half the pressure: the packing dilates; twice the pressure: it compacts. Only z moves.
    if (factor < 1.0)
      EXPECT_GT(v, v0 * 1.0001);
    else
      EXPECT_LT(v, v0 / 1.0001);
    EXPECT_EQ(b.system().box.length.x(), a.system().box.length.x());
    // Energy balance with the barostat's work (as without it: 1 %, here measured to 1e-3).
    const double work = end.ledger.work() - start.ledger.work();
    const double change = end.energy() - start.energy();
    const double dissipated = end.ledger.dissipated() - start.ledger.dissipated();
    std::printf("  balance: work %.6e (barostat %.3e), residual %.3e\n", work,
                end.ledger.work_barostat - start.ledger.work_barostat,
                (work - change - dissipated) / work);
    EXPECT_LT(std::abs((work - change - dissipated) / work), 1e-2);
  }
}

TEST(Barostat, RestartIsBitIdentical) {
  Simulation a = sheared_packing();
  Simulation b(barostat_config(a, -50.0), a.system());
  for (int k = 0; k < 1000; ++k)
    b.step();
  const Simulation::Checkpoint c = b.checkpoint();
  Simulation r(b.config(), c);
  for (int k = 0; k < 1000; ++k) {
    b.step();
    r.step();
  }
  EXPECT_EQ(b.system().box.length, r.system().box.length);
  EXPECT_EQ(b.system().box.le_offset, r.system().box.le_offset);
  EXPECT_TRUE(b.system().position == r.system().position);
  EXPECT_TRUE(b.system().velocity == r.system().velocity);
  EXPECT_EQ(b.observables().ledger.work(), r.observables().ledger.work());
  EXPECT_NE(b.system().box.length.z(), a.system().box.length.z()); // the box did move
}

TEST(Barostat, BadTargetIsRefused) {
  Config cfg;
  cfg.barostat.enabled = true;
  cfg.barostat.target_szz = 10.0; // tensile
  EXPECT_THROW(cfg.validate(), InputError);
  cfg.barostat.target_szz = -10.0;
  cfg.barostat.relaxation_time = 0.0;
  EXPECT_THROW(cfg.validate(), InputError);
}

} // namespace
} // namespace enduring::dem
