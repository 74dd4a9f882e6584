// Energy: conservation without dissipation (second order in dt), and the energy balance under
// shear with dissipation, which must fail when the streaming term is dropped.
#include "dem/prepare.hpp"
#include "dem/simulation.hpp"
#include "helpers.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

namespace enduring::dem {
namespace {

using test::steady_shear;

/// 256 spheres from an FCC lattice at theta_p = 0.6 with random velocities (rms 1): a dense
/// fluid with about a contact per particle at any time.
System dense_fluid(std::uint64_t seed) {
  System s = fcc_lattice(4, 0.6);
  assign_random_velocities(s, 1.0, seed, 1.0);
  return s;
}

/// Maximum of |E(t) - E(0)| / E(0) over `steps` steps.
double max_energy_error(double dt, int steps, double exponent) {
  Config cfg;
  cfg.dt = dt;
  cfg.contact.damping = 0.0;
  cfg.contact.mu = 0.0;
  cfg.contact.exponent = exponent;
  Simulation sim(cfg, dense_fluid(7));
  const double e0 = sim.observables().energy();
  double worst = 0.0;
  for (int k = 0; k < steps; ++k) {
    sim.step();
    worst = std::max(worst, std::abs(sim.observables().energy() - e0) / e0);
  }
  return worst;
}

TEST(Energy, ConservedWithoutDissipation) {
  // dt = 1e-4 ~ t_c/50 (t_c = pi sqrt(m_eff R / K_n) = 4.97e-3 without damping).
  const double err = max_energy_error(1e-4, 100000, 1.0);
  std::printf("energy, linear, 1e5 steps at dt = 1e-4: max |dE|/E = %.3e\n", err);
  EXPECT_LT(err, 1e-3);
}

TEST(Energy, ErrorIsSecondOrderInTimeStep) {
  // Same simulated time (t = 2); velocity Verlet is second order: the error falls by 4 when dt
  // is halved; the issue asks for at least 3.5.
  for (const double p : {1.0, 1.5}) {
    const double dt = p == 1.0 ? 1e-4 : 2e-4;
    const int steps = int(std::lround(2.0 / dt));
    const double e1 = max_energy_error(dt, steps, p);
    const double e2 = max_energy_error(0.5 * dt, 2 * steps, p);
    std::printf("energy, p = %g: max |dE|/E = %.3e (dt), %.3e (dt/2), ratio %.2f\n", p, e1, e2,
                e1 / e2);
    EXPECT_GE(e1 / e2, 3.5);
  }
}

struct Balance {
  double work = 0, change = 0, dissipated = 0;
  double residual() const { return (work - change - dissipated) / work; }
};

/// Shears the dense fluid (gamma_dot = 1, R_e = 20.04, mu = 0.3) to a strain of 2, then
/// measures the energy balance over a window of strain 3.
Balance shear_balance(bool streaming, ContactConfig contact = {}, double window = 3.0) {
  Config cfg;
  cfg.shear = steady_shear(1.0);
  cfg.streaming_in_relative_velocity = streaming;
  cfg.contact = contact;
  Simulation sim(cfg, dense_fluid(11));
  sim.advance_to(2.0);
  const Observables a = sim.observables();
  sim.advance_to(2.0 + window);
  const Observables b = sim.observables();
  Balance r;
  r.work = b.ledger.work() - a.ledger.work();
  r.change = b.energy() - a.energy();
  r.dissipated = b.ledger.dissipated() - a.ledger.dissipated();
  std::printf("balance (streaming %s): work %.6e, d(K+U) %.6e, dissipated %.6e "
              "[normal %.3e tangential %.3e sliding %.3e breakage %.3e], residual %.3e\n",
              streaming ? "on" : "off", r.work, r.change, r.dissipated,
              b.ledger.dissipated_normal - a.ledger.dissipated_normal,
              b.ledger.dissipated_tangential - a.ledger.dissipated_tangential,
              b.ledger.dissipated_sliding - a.ledger.dissipated_sliding,
              b.ledger.dissipated_breakage - a.ledger.dissipated_breakage, r.residual());
  return r;
}

TEST(Energy, ShearWorkEqualsChangePlusDissipation) {
  const Balance r = shear_balance(true);
  EXPECT_GT(r.work, 0.0); // sigma_xz > 0 (tension positive) in steady shear
  // The issue asks for 1 %. The ledger is second order (dashpots on predicted velocities,
  // tangential work by the trapezoidal rule) and closes to about 2e-5 here; 1e-3 keeps a wide
  // margin while still catching a first-order accounting error (about 1 % at this dt).
  EXPECT_LT(std::abs(r.residual()), 1e-3);
}

TEST(Energy, BalanceClosesWithEveryDissipationChannel) {
  // Tangential dashpot on, tension forbidden (the clipped dashpot dissipates differently),
  // and the Hertz law: each closes to 1 % as well.
  ContactConfig c;
  c.tangential_damping = 5.0;
  c.forbid_tension = true;
  EXPECT_LT(std::abs(shear_balance(true, c, 1.0).residual()), 1e-3);
  ContactConfig h;
  h.exponent = 1.5;
  EXPECT_LT(std::abs(shear_balance(true, h, 1.0).residual()), 1e-3);
}

TEST(Energy, BalanceFailsWithoutStreamingTerm) {
  // The negative control: the contact laws see the wrong relative velocity, so the power they
  // dissipate and store no longer matches the work of the shear (measured: about 6 %).
  const Balance r = shear_balance(false);
  EXPECT_GT(std::abs(r.residual()), 0.01);
}

} // namespace
} // namespace enduring::dem

namespace enduring::dem {
namespace {

/// Perturb segment (paper Sec. IV's environmental kicks) on the dense fluid at rest in the mean:
/// the kicks keep the momentum, their energy is booked in the ledger, so the balance closes with
/// the kicks as the only input; a stop segment afterwards adds nothing.
TEST(Energy, RandomKicksKeepMomentumAndBalance) {
  Config cfg;
  cfg.shear = Schedule::parse("perturb(amplitude=0.5, kick_rate=5, duration=1); stop(duration=1)");
  cfg.seed = 99;
  System s = fcc_lattice(4, 0.6);
  Simulation sim(cfg, s);
  const Observables a = sim.observables();
  sim.advance_to(1.0);
  const Observables b = sim.observables();
  sim.advance_to(2.0);
  const Observables c = sim.observables();
  const double input = b.ledger.work() - a.ledger.work();
  // About 256 * 5 kick pairs, each adding about m a^2 (two particles, a = 0.5) to the energy
  // minus what collisions dissipate meanwhile.
  EXPECT_GT(input, 0.25 * 1280 * 0.25);
  EXPECT_EQ(b.ledger.work_shear(), 0.0);
  EXPECT_EQ(c.ledger.work_perturbation, b.ledger.work_perturbation);
  const double residual =
      (input - (b.energy() - a.energy()) - (b.ledger.dissipated() - a.ledger.dissipated())) / input;
  std::printf("kicks: input %.4e, residual %.3e, |P| = %.2e\n", input, residual,
              sim.system().momentum().norm());
  EXPECT_LT(std::abs(residual), 1e-3); // measured 1e-4
  EXPECT_LT(sim.system().momentum().norm(), 1e-12 * 256);
  // Another seed kicks differently.
  Config other = cfg;
  other.seed = 100;
  Simulation sim2(other, s);
  sim2.advance_to(1.0);
  EXPECT_NE(sim2.observables().ledger.work_perturbation, b.ledger.work_perturbation);
}

} // namespace
} // namespace enduring::dem
