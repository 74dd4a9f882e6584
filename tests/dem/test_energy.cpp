// Energy: conservation without dissipation (second order in dt), and the energy balance under
// shear with dissipation, which must fail when the streaming term is dropped.
#include "dem/prepare.hpp"
#include "dem/simulation.hpp"
#include "helpers.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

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

/// (E(t_k) - E(0)) / E(0) after each of `steps` steps, without dissipation.
std::vector<double> energy_errors(double dt, int steps, double exponent) {
  Config cfg;
  cfg.dt = dt;
  cfg.contact.damping = 0.0;
  cfg.contact.mu = 0.0;
  cfg.contact.exponent = exponent;
  Simulation sim(cfg, dense_fluid(7));
  const double e0 = sim.observables().energy();
  std::vector<double> err;
  err.reserve(std::size_t(steps));
  for (int k = 0; k < steps; ++k) {
    sim.step();
    err.push_back((sim.observables().energy() - e0) / e0);
  }
  return err;
}

/// Maximum of |E(t) - E(0)| / E(0) over `steps` steps.
double max_energy_error(double dt, int steps, double exponent) {
  double worst = 0.0;
  for (const double e : energy_errors(dt, steps, exponent))
    worst = std::max(worst, std::abs(e));
  return worst;
}

/// Least-squares slope of y[k] against t = (k + 1) dt over k in [begin, end).
double slope(const std::vector<double>& y, std::size_t begin, std::size_t end, double dt) {
  double st = 0, sy = 0;
  for (std::size_t k = begin; k < end; ++k) {
    st += double(k + 1) * dt;
    sy += y[k];
  }
  const double n = double(end - begin), tm = st / n, ym = sy / n;
  double stt = 0, sty = 0;
  for (std::size_t k = begin; k < end; ++k) {
    const double t = double(k + 1) * dt - tm;
    stt += t * t;
    sty += t * (y[k] - ym);
  }
  return sty / stt;
}

/// Secular drift of a relative energy error e[k] = e(t = (k + 1) dt) (e(0) = 0): the
/// least-squares slope over the second half times the run's duration T, and the standard
/// deviation that statistic has if the error is a zero-mean random walk with the diffusion D the
/// first half shows, D = <(e(t + tau) - e(t))^2> / tau over its blocks of `block` steps. For a
/// random walk (Brownian motion) the least-squares slope over a window W has variance 6 D / (5 W).
struct Drift {
  double drift = 0.0, sigma = 0.0;
};
Drift drift_of(const std::vector<double>& e, double dt, std::size_t block) {
  const std::size_t n = e.size(), half = n / 2;
  const double duration = double(n) * dt, window = double(n - half) * dt;
  double sum2 = 0.0, prev = 0.0;
  std::size_t blocks = 0;
  for (std::size_t k = block - 1; k < half; k += block, ++blocks) {
    sum2 += (e[k] - prev) * (e[k] - prev);
    prev = e[k];
  }
  const double diffusion = sum2 / double(blocks) / (double(block) * dt);
  Drift d;
  d.drift = slope(e, half, n, dt) * duration;
  d.sigma = duration * std::sqrt(6.0 * diffusion / (5.0 * window));
  return d;
}

TEST(Energy, ConservedWithoutDissipation) {
  // dt = 1e-4 ~ t_c/50 (t_c = pi sqrt(m_eff R / K_n) = 4.97e-3 without damping).
  const double dt = 1e-4;
  const std::vector<double> e = energy_errors(dt, 100000, 1.0);
  double err = 0.0;
  for (const double x : e)
    err = std::max(err, std::abs(x));
  std::printf("energy, linear, 1e5 steps at dt = 1e-4: max |dE|/E = %.3e\n", err);
  EXPECT_LT(err, 1e-3);
  // Without secular drift. The error is not a bounded oscillation here but a zero-mean random
  // walk: each contact starts and ends between steps, where the linear force has a kink, and
  // leaves an O(K_n v^2 dt^2) error of either sign (measured: <(de)^2>/tau is flat, 3e-9 per
  // unit time, from tau = 0.05 to 5; it falls 13-fold at dt/2). So the fluctuation of the first
  // half is measured as that walk's diffusion (blocks of 0.1), and the drift statistic (slope
  // over the second half x duration) must stay within 3 standard deviations of what such a walk
  // gives: over 24 seeds |drift|/sigma was at most 1.5 (rms 0.7, no common sign). A steady loss
  // (a normal dashpot R_e = 5e-3, 2.5e-4 of the paper's) gives 4.3 sigma. With one run of this
  // walk the resolution, 3 sigma ~ 9e-4 over t = 10, is about the maximum-error bound itself;
  // the Hertz test below resolves a drift rate 15 times smaller.
  const Drift d = drift_of(e, dt, 1000);
  std::printf("energy drift: slope x duration = %.3e, random-walk sigma = %.3e (%.2f sigma)\n",
              d.drift, d.sigma, d.drift / d.sigma);
  EXPECT_LT(std::abs(d.drift), 3.0 * d.sigma);
}

TEST(Energy, HertzErrorHasNoSecularDrift) {
  // The Hertz force has no kink at contact (dF/dDelta = 0 at Delta = 0), so its error is 40
  // times smaller and mostly a bounded fluctuation: the same statistic resolves a drift of
  // 5e-5 over t = 5 (the block diffusion at tau = 0.1 overstates the slower diffusion at longer
  // lags, so sigma is an upper bound here: over 8 seeds |drift|/sigma <= 0.3). A normal dashpot
  // R_e = 1e-4 (5e-6 of the paper's) drifts by 3.6 sigma, with a maximum error of only 6e-5.
  const double dt = 1e-4;
  const std::vector<double> e = energy_errors(dt, 50000, 1.5);
  const Drift d = drift_of(e, dt, 1000);
  std::printf("energy drift, Hertz: slope x duration = %.3e, random-walk sigma = %.3e (%.2f "
              "sigma)\n",
              d.drift, d.sigma, d.drift / d.sigma);
  EXPECT_LT(std::abs(d.drift), 3.0 * d.sigma);
  EXPECT_LT(d.sigma, 3e-5); // the statistic is that sensitive (measured 1e-5)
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
