// Binary collisions against closed forms (linear spring-dashpot, undamped Hertz) and against a
// converged RK4 solution of the same ODE (damped Hertz). Eq. 8 with m_eff = m/2 = 0.5, R = 1.
#include "dem/simulation.hpp"
#include "helpers.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>

namespace enduring::dem {
namespace {

using test::head_on_pair;
using test::overlap01;

constexpr double pi = units::pi;
constexpr double m_eff = 0.5;

/// Result of a simulated collision: times by linear interpolation between steps.
struct Collision {
  double start = -1, end = -1; ///< overlap begins / ends
  double force_end = -1;       ///< the normal force first vanishes (no-tension runs)
  double restitution = 0;      ///< -v_r(after) / v_r(before)
  double life_span_event = -1; ///< broken() time minus birth time, from the observer
};

struct LifeSpan : ContactObserver {
  double life = -1;
  void broken(std::size_t, std::size_t, double birth, double time) override { life = time - birth; }
};

/// The normal force of Eq. 8 reconstructed at full steps from the state (positions and
/// velocities at the same time), before clipping.
double unclipped_force(const Simulation& sim, const ContactConfig& c) {
  const System& s = sim.system();
  const Vec3 d = s.position[1] - s.position[0];
  const double vr = (s.velocity[1] - s.velocity[0]).dot(d.normalized());
  const double x = overlap01(sim);
  return c.kn * std::pow(x, c.exponent) - c.damping * vr;
}

/// Collides the pair `pair` (particle 0 left of particle 1 on the x axis, approaching at
/// relative speed v).
Collision collide(const ContactConfig& contact, double v, double dt, const System& pair) {
  Config cfg;
  cfg.contact = contact;
  cfg.dt = dt;
  Simulation sim(cfg, pair);
  LifeSpan obs;
  sim.add_observer(obs);
  Collision c;
  double prev_overlap = overlap01(sim), prev_t = sim.time();
  double prev_force = 0.0;
  for (int k = 0; k < 10000000; ++k) {
    sim.step();
    const double ov = overlap01(sim), t = sim.time();
    const double f = unclipped_force(sim, contact);
    if (c.start < 0 && ov > 0)
      c.start = prev_t + (t - prev_t) * (-prev_overlap) / (ov - prev_overlap);
    if (c.start >= 0 && c.force_end < 0 && prev_overlap > 0 && f <= 0 && prev_force > 0)
      c.force_end = prev_t + (t - prev_t) * prev_force / (prev_force - f);
    if (c.start >= 0 && ov <= 0) {
      c.end = prev_t + (t - prev_t) * prev_overlap / (prev_overlap - ov);
      break;
    }
    prev_overlap = ov;
    prev_t = t;
    prev_force = ov > 0 ? f : 0.0;
  }
  sim.step(); // one more step: the observer sees the breakage, velocities are free
  const System& s = sim.system();
  c.restitution = (s.velocity[1] - s.velocity[0]).x() / v;
  c.life_span_event = obs.life;
  return c;
}

/// Two unit spheres; start 2.5 steps before touching so that the contact starts between
/// evaluations.
Collision collide(const ContactConfig& contact, double v, double dt) {
  return collide(contact, v, dt, head_on_pair(v, 2.5 * v * dt));
}

ContactConfig linear() {
  return ContactConfig{};
}

// dt = 1e-6 = t_c/5000: the dashpot sees velocities half a step old, a relative error of
// order R_e dt / m_eff = 4e-5 in omega_d; the interpolated crossing times are exact to O(dt^2).
// Hence the 0.1 % tolerances of the issue are met with a wide margin.
constexpr double collision_dt = 1e-6;

TEST(Collision, LinearSpringDashpotMatchesClosedForm) {
  const ContactConfig c = linear();
  const double wd = std::sqrt(c.kn / m_eff - std::pow(c.damping / (2 * m_eff), 2));
  const double tc = pi / wd;
  const double e = std::exp(-pi * c.damping / (2 * m_eff * wd));
  EXPECT_NEAR(tc, 4.970e-3, 1e-6);
  EXPECT_NEAR(e, 0.9052, 1e-4);
  for (const double v : {0.05, 0.5, 2.0}) { // linear: independent of the impact speed
    const Collision col = collide(c, v, collision_dt);
    const double duration = col.end - col.start;
    RecordProperty("linear_tc_v" + std::to_string(v), std::to_string(duration));
    std::printf("linear v=%g: t_c = %.6e (closed form %.6e), e = %.6f (closed form %.6f)\n", v,
                duration, tc, col.restitution, e);
    EXPECT_NEAR(duration, tc, 1e-3 * tc);
    EXPECT_NEAR(col.restitution, e, 1e-3 * e);
    // Events: life span = breakage evaluation - formation evaluation, both detected up to one
    // step late, so within dt of the interpolated duration.
    EXPECT_NEAR(col.life_span_event, duration, 1.01 * collision_dt);
  }
}

/// Unequal spheres: R_a = 1, R_b = 0.5, m_a = 1, m_b = 0.125, so R_pair = 2 R_a R_b / (R_a +
/// R_b) = 2/3 and m_eff = m_a m_b / (m_a + m_b) = 1/9; the linear law K_n Delta / R_pair then
/// gives omega_d = sqrt(K_n / (R_pair m_eff) - (R_e / (2 m_eff))^2).
TEST(Collision, UnequalSpheresUsePairRadiusAndReducedMass) {
  const ContactConfig c = linear();
  const double r_pair = 2.0 / 3.0, me = 1.0 / 9.0, v = 0.4;
  const double wd = std::sqrt(c.kn / (r_pair * me) - std::pow(c.damping / (2 * me), 2));
  const double tc = pi / wd, e = std::exp(-pi * c.damping / (2 * me * wd));
  System s;
  s.box.length = Vec3::Constant(40.0);
  const double gap = 2.5 * v * collision_dt;
  s.add(Vec3(-1.0 - 0.5 * gap, 0, 0), Vec3(v * 0.125 / 1.125, 0, 0), Vec3::Zero(), 1.0, 1.0);
  s.add(Vec3(0.5 + 0.5 * gap, 0, 0), Vec3(-v / 1.125, 0, 0), Vec3::Zero(), 0.5, 0.125);
  const Collision col = collide(c, v, collision_dt, s);
  std::printf("unequal spheres: t_c = %.6e (closed form %.6e), e = %.6f (%.6f)\n",
              col.end - col.start, tc, col.restitution, e);
  EXPECT_NEAR(col.end - col.start, tc, 1e-3 * tc);
  EXPECT_NEAR(col.restitution, e, 1e-3 * e);
}

TEST(Collision, LinearWithoutTensionEndsWhenForceVanishes) {
  ContactConfig c = linear();
  c.forbid_tension = true;
  const double wd = std::sqrt(c.kn / m_eff - std::pow(c.damping / (2 * m_eff), 2));
  const double t_force =
      (pi - std::atan(c.damping * wd / (c.kn - c.damping * c.damping / (2 * m_eff)))) / wd;
  EXPECT_NEAR(t_force, 4.870e-3, 1e-6);
  const Collision col = collide(c, 0.5, collision_dt);
  const double duration = col.force_end - col.start;
  std::printf("no tension: force ends at %.6e (closed form %.6e), overlap ends at %.6e, "
              "e = %.6f (0.9070)\n",
              duration, t_force, col.end - col.start, col.restitution);
  EXPECT_NEAR(duration, t_force, 1e-3 * t_force);
  // After the force ends the spheres separate freely: e = -dDelta/dt at the force end / v.
  // Closed form of the damped oscillator at t_force (restitution of the force pulse):
  const double zeta_w = c.damping / (2 * m_eff);
  const double ddelta =
      std::exp(-zeta_w * t_force) * (std::cos(wd * t_force) - zeta_w / wd * std::sin(wd * t_force));
  EXPECT_NEAR(-ddelta, 0.9070, 1e-4);
  EXPECT_NEAR(col.restitution, -ddelta, 1e-3 * 0.907);
  // The overlap itself still ends later (at the free-flight time, not the oscillator's t_c).
  EXPECT_GT(col.end - col.start, duration);
}

TEST(Collision, HertzUndampedMatchesClosedForm) {
  ContactConfig c;
  c.exponent = 1.5;
  c.damping = 0.0;
  // F = K_n (Delta/R)^{3/2} with R = 1 is F = k Delta^{3/2}, k = K_n, for which
  // t_c = 2.9432 (5 m_eff / (4 k))^{2/5} v^{-1/5} (2.9432 = 2 int_0^1 dx / sqrt(1 - x^{5/2})).
  auto tc_of = [&](double v) {
    return 2.9432 * std::pow(5 * m_eff / (4 * c.kn), 0.4) * std::pow(v, -0.2);
  };
  EXPECT_NEAR(tc_of(0.2), 2.551e-2, 1e-5);
  for (const double v : {0.05, 0.2, 1.0, 4.0}) {
    const Collision col = collide(c, v, collision_dt);
    const double duration = col.end - col.start;
    std::printf("Hertz v=%g: t_c = %.6e (closed form %.6e), e = %.7f\n", v, duration, tc_of(v),
                col.restitution);
    // 0.5 % (the issue); the closed-form constant itself is good to 1e-5.
    EXPECT_NEAR(duration, tc_of(v), 5e-3 * tc_of(v));
    // No dissipation: the rebound speed equals the impact speed up to the O(dt^2) error of
    // velocity Verlet through the (smooth) Hertz force.
    EXPECT_NEAR(col.restitution, 1.0, 1e-4);
  }
}

/// RK4 on m_eff Delta'' = -(K_n Delta^{3/2} + R_e Delta') from Delta = 0, Delta' = v until
/// Delta returns to 0; duration by linear interpolation, e = -Delta'(end)/v.
std::pair<double, double> hertz_ode(double kn, double re, double v, double h) {
  auto acc = [&](double x, double xd) {
    return -(kn * std::pow(std::max(x, 0.0), 1.5) + re * xd) / m_eff;
  };
  double t = 0, x = 0, xd = v;
  for (;;) {
    const double k1x = xd, k1v = acc(x, xd);
    const double k2x = xd + 0.5 * h * k1v, k2v = acc(x + 0.5 * h * k1x, xd + 0.5 * h * k1v);
    const double k3x = xd + 0.5 * h * k2v, k3v = acc(x + 0.5 * h * k2x, xd + 0.5 * h * k2v);
    const double k4x = xd + h * k3v, k4v = acc(x + h * k3x, xd + h * k3v);
    const double xn = x + h / 6 * (k1x + 2 * k2x + 2 * k3x + k4x);
    const double vn = xd + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v);
    if (t > 0 && xn <= 0) {
      const double s = x / (x - xn);
      return {t + s * h, -(xd + s * (vn - xd)) / v};
    }
    t += h;
    x = xn;
    xd = vn;
  }
}

TEST(Collision, DampedHertzMatchesConvergedOde) {
  ContactConfig c;
  c.exponent = 1.5;
  const double v = 0.2;
  const auto [t1, e1] = hertz_ode(c.kn, c.damping, v, 1e-7);
  const auto [t2, e2] = hertz_ode(c.kn, c.damping, v, 5e-8);
  // Converged: halving the RK4 step changes nothing at the 1e-7 level.
  EXPECT_NEAR(t1, t2, 1e-7 * t2);
  EXPECT_NEAR(e1, e2, 1e-7);
  const Collision col = collide(c, v, collision_dt);
  const double duration = col.end - col.start;
  std::printf("damped Hertz v=0.2: DEM t_c = %.6e e = %.5f; ODE t_c = %.6e e = %.5f "
              "(paper-derived 2.741e-2, 0.542)\n",
              duration, col.restitution, t2, e2);
  // The DEM uses half-step velocities in the dashpot (first order in R_e dt / m_eff ~ 4e-5).
  EXPECT_NEAR(duration, t2, 1e-3 * t2);
  EXPECT_NEAR(col.restitution, e2, 1e-3 * e2);
  // The numbers for v = 0.2, R_e = 20.04, K_n = 2e5, R = 1, m = 1, to the precision
  // they are printed with (one unit of the last digit): the converged ODE and the DEM. The DEM
  // agrees with the ODE to better than 1e-5 relative, well inside these bounds.
  EXPECT_NEAR(t2, 2.741e-2, 0.001e-2);
  EXPECT_NEAR(e2, 0.542, 0.001);
  EXPECT_NEAR(duration, 2.741e-2, 0.001e-2);
  EXPECT_NEAR(col.restitution, 0.542, 0.001);
}

} // namespace
} // namespace enduring::dem
