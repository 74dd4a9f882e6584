// The DEM under an oscillatory shear schedule, gamma_dot(t) = gamma0 sin(2 pi t/T + phase): the
// accumulated strain is the schedule's exact integral, the Lees–Edwards offset follows it (also
// for a particle crossing the z face, against the closed-form SLLOD free flight), and the energy
// balance closes as in steady shear.
#include "dem/prepare.hpp"
#include "dem/simulation.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace enduring::dem {
namespace {

constexpr double pi = units::pi;

Schedule oscillation(double gamma0, double period, double phase, double cycles) {
  Segment s;
  s.kind = SegmentKind::oscillate;
  s.amplitude = gamma0;
  s.period = period;
  s.phase = phase;
  s.cycles = cycles;
  s.duration = cycles * period;
  return Schedule({s});
}

/// gamma(t) = integral of gamma0 sin(2 pi s/T + phase) ds from 0 to t; for phase 0 this is
/// gamma0 T/(2 pi) (1 - cos(2 pi t/T)).
double strain_of(double gamma0, double period, double phase, double t) {
  return gamma0 * period / (2 * pi) * (std::cos(phase) - std::cos(2 * pi * t / period + phase));
}
/// The integral of strain_of from 0 to t.
double strain_integral(double gamma0, double period, double phase, double t) {
  const double w = 2 * pi / period;
  return gamma0 / w * (t * std::cos(phase) - (std::sin(w * t + phase) - std::sin(phase)) / w);
}

/// The offset of the image across the top z face for strain g: L_z g modulo L_x, in [0, L_x).
double offset_of(double lz, double lx, double g) {
  const double o = std::fmod(lz * g, lx);
  return o < 0 ? o + lx : o;
}

/// Distance of a and b on a circle of circumference l.
double periodic_distance(double a, double b, double l) {
  const double d = std::fmod(std::abs(a - b), l);
  return std::min(d, l - d);
}

/// A lone particle that crosses the top z face during the oscillation. Free SLLOD flight
/// (u_z constant, du_x/dt = -gamma_dot u_z) gives the unwrapped position
///   x(t) = x0 + u_x0 t + z0 gamma(t) + u_z (t gamma(t) - 2 Gamma(t)),  Gamma = int gamma dt,
/// and after the crossing the particle is its Lees–Edwards image, x - L_z gamma(t) (mod L_x):
/// the offset must follow the oscillating strain, not a steady one. Strain and offset are checked
/// every step to round-off (the strain is the schedule's exact integral); the position to 1e-7,
/// the O(dt^2) error of the kicks' trapezoidal rule for gamma (about 1e-9 here; a wrong offset
/// is off by O(L_z gamma) ~ 1).
TEST(Oscillation, StrainAndLeesEdwardsOffsetFollowTheSchedule) {
  for (const double phase : {0.0, 0.5 * pi}) { // phase pi/2: the strain goes negative
    const double gamma0 = 2.0, period = 0.5, lx = 7.0, lz = 10.0;
    Config cfg;
    cfg.shear = oscillation(gamma0, period, phase, 2.0);
    System s;
    s.box.length = Vec3(lx, 8.0, lz);
    const Vec3 x0(1.0, 2.0, 0.5 * lz - 0.3), u0(0.1, 0.2, 0.5);
    s.add(x0, u0, Vec3::Zero(), 1.0, 1.0);
    Simulation sim(cfg, s);
    double min_strain = 0.0, max_offset_error = 0.0, max_strain_error = 0.0, max_x_error = 0.0;
    bool crossed = false;
    int offset_at_lx = 0;
    while (sim.time() < cfg.shear.end_time() - 0.5 * cfg.dt) {
      sim.step();
      const double t = sim.time();
      const double g = strain_of(gamma0, period, phase, t);
      min_strain = std::min(min_strain, g);
      max_strain_error = std::max(max_strain_error, std::abs(sim.strain() - g));
      const Box& box = sim.system().box;
      max_offset_error =
          std::max(max_offset_error, periodic_distance(box.le_offset, offset_of(lz, lx, g), lx));
      // Box documents [0, L_x). When L_z gamma is a tiny negative number fmod gives -1e-16, and
      // -1e-16 + L_x rounds to L_x: Box::set_strain maps that to 0 (the same image). Counted: the
      // phase pi/2 run ends its whole cycles there.
      ASSERT_GE(box.le_offset, 0.0);
      ASSERT_LT(box.le_offset, lx) << "t = " << t;
      if (lz * g < 0.0 && lz * g > -1e-15 * lx)
        ++offset_at_lx;
      // The particle.
      const double z = x0.z() + u0.z() * t;
      const double x = x0.x() + u0.x() * t + x0.z() * g +
                       u0.z() * (t * g - 2.0 * strain_integral(gamma0, period, phase, t));
      const Vec3& p = sim.system().position[0];
      crossed = crossed || z > 0.5 * lz;
      const double expect_x = crossed ? x - lz * g : x;
      max_x_error = std::max(max_x_error, periodic_distance(p.x(), expect_x, lx));
      ASSERT_NEAR(p.z(), crossed ? z - lz : z, 1e-10);
      const Vec3& u = sim.system().velocity[0];
      ASSERT_NEAR(u.x(), u0.x() - u0.z() * g, 1e-7); // peculiar u_x, continuous across the face
    }
    std::printf("oscillation phase %.3f: max |strain error| %.2e, max offset error %.2e, "
                "max x error %.2e, min strain %.3f, tiny negative L_z gamma at %d steps\n",
                phase, max_strain_error, max_offset_error, max_x_error, min_strain, offset_at_lx);
    EXPECT_TRUE(crossed);
    // The exact integral of the schedule at t = k dt against the closed form: the same formula
    // in another arrangement, so round-off (the strain is O(1)).
    EXPECT_LT(max_strain_error, 1e-13);
    EXPECT_LT(max_offset_error, 1e-12 * lz); // fmod of L_z gamma: round-off of L_z gamma
    EXPECT_LT(max_x_error, 1e-7);
    EXPECT_NEAR(sim.strain(), 0.0, 1e-13); // whole cycles: the strain returns to zero
    if (phase != 0.0) {
      EXPECT_LT(min_strain, -0.1);
    }
  }
}

/// Energy balance under oscillation: the dense fluid of test_energy.cpp (256 spheres, theta_p =
/// 0.6, rms speed 1; R_e = 20.04, mu = 0.3) under gamma_dot = 2 sin(2 pi t), over the second
/// and third cycles. The work of the shear changes sign within each cycle (the elastic part is
/// given back); over the window work = change of K + U + dissipation, to the steady-shear test's
/// 1e-3 (Energy.ShearWorkEqualsChangePlusDissipation: the ledger is second order in dt).
TEST(Oscillation, EnergyBalanceCloses) {
  Config cfg;
  cfg.shear = oscillation(2.0, 1.0, 0.0, 3.0);
  System s = fcc_lattice(4, 0.6);
  assign_random_velocities(s, 1.0, 11, 1.0);
  Simulation sim(cfg, s);
  sim.advance_to(1.0);
  const Observables a = sim.observables();
  double work_min = 0.0, work_max = 0.0; // of the work since a: it must not be monotone
  while (sim.time() < 3.0 - 0.5 * cfg.dt) {
    sim.advance_to(std::min(3.0, sim.time() + 0.05));
    const double w = sim.observables().ledger.work() - a.ledger.work();
    work_min = std::min(work_min, w);
    work_max = std::max(work_max, w);
  }
  const Observables b = sim.observables();
  const double work = b.ledger.work() - a.ledger.work();
  const double change = b.energy() - a.energy();
  const double dissipated = b.ledger.dissipated() - a.ledger.dissipated();
  const double residual = (work - change - dissipated) / work;
  std::printf("oscillation balance: work %.6e (range %.3e .. %.3e), d(K+U) %.6e, dissipated "
              "%.6e, residual %.3e, strain %.2e\n",
              work, work_min, work_max, change, dissipated, residual, b.strain);
  EXPECT_GT(work, 0.0);
  EXPECT_GT(dissipated, 0.0);
  EXPECT_LT(std::abs(residual), 1e-3);
}

} // namespace
} // namespace enduring::dem
