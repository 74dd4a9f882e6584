// The tangential law and the contact history: Coulomb slip, carrying the spring with a rigidly
// rotating pair, contact identity across Lees–Edwards boundary crossings.
#include "dem/contact_law.hpp"
#include "dem/simulation.hpp"
#include "helpers.hpp"

#include <gtest/gtest.h>

namespace enduring::dem {
namespace {

using test::steady_shear;

TEST(TangentialLaw, SlidesAtCoulombLimitAndRescalesSpring) {
  ContactConfig c;
  const TangentialLaw law(c);
  const double fn = 123.0, kt = law.stiffness(1.0);
  const Vec3 vt(3.0, -4.0, 0.0); // 5 units/time: K_t |v_t| dt >> mu F_n
  const TangentialForce t = law(Vec3::Zero(), Vec3::Zero(), vt * 1e-3, vt, fn, 1.0);
  EXPECT_TRUE(t.sliding);
  EXPECT_NEAR(t.force.norm(), c.mu * fn, 1e-12 * fn);
  EXPECT_NEAR(t.force.normalized().dot(vt.normalized()), 1.0, 1e-14); // a dragged along by b
  EXPECT_NEAR(t.spring.norm(), c.mu * fn / kt, 1e-14);
  // Work done (trapezoidal: the force rises from 0 to mu F_n over the displacement) minus the
  // stored part K_t |s|^2 / 2.
  EXPECT_NEAR(t.dissipated_sliding, 0.5 * c.mu * fn * 5.0 * 1e-3 - t.elastic_energy, 1e-12);
  // Below the limit: a pure spring.
  const TangentialForce s = law(Vec3::Zero(), Vec3::Zero(), vt * 1e-7, vt, fn, 1.0);
  EXPECT_FALSE(s.sliding);
  EXPECT_NEAR((s.force - kt * vt * 1e-7).norm(), 0.0, 1e-14);
  EXPECT_NEAR(s.dissipated_dashpot, 0.0, 1e-20); // a sticking spring stores all its work
}

/// The optional tangential dashpot before slip: the force on a from b is the spring part plus
/// eta_t v_t (v_t of b relative to a), i.e. the force on b is -K_t s - eta_t v_t; the dashpot
/// does not enter the stored spring, and its dissipation is the trapezoidal work minus the
/// stored-energy change.
TEST(TangentialLaw, DashpotAddsEtaTimesTangentialVelocityBeforeSlip) {
  ContactConfig c;
  c.tangential_damping = 7.5;
  const TangentialLaw law(c);
  const double r_pair = 0.8, kt = law.stiffness(r_pair);
  ASSERT_NEAR(kt, c.kt_ratio * c.kn / r_pair, 1e-12 * kt);
  const Vec3 s_old(1e-4, -2e-4, 0.0), ds(3e-6, 1e-6, 0.0), vt(0.3, 0.1, 0.0);
  const Vec3 f_old = kt * s_old + c.tangential_damping * Vec3(0.25, 0.15, 0.0);
  const double fn = 1e4; // mu F_n = 3000 >> |F_t| ~ 15: sticking
  const TangentialForce t = law(s_old, f_old, ds, vt, fn, r_pair);
  ASSERT_FALSE(t.sliding);
  const Vec3 spring = s_old + ds;
  const Vec3 expected = kt * spring + c.tangential_damping * vt;
  EXPECT_NEAR((t.force - expected).norm(), 0.0, 1e-13 * expected.norm());
  // The dashpot part is a sizeable share of the force (the check above would see it missing).
  EXPECT_GT((c.tangential_damping * vt).norm(), 0.1 * expected.norm());
  EXPECT_NEAR((t.spring - spring).norm(), 0.0, 1e-18);
  EXPECT_NEAR(t.elastic_energy, 0.5 * kt * spring.squaredNorm(), 1e-15);
  const double dissipated =
      0.5 * (f_old + expected).dot(ds) - 0.5 * kt * (spring.squaredNorm() - s_old.squaredNorm());
  EXPECT_NEAR(t.dissipated_dashpot, dissipated, 1e-12 * std::abs(dissipated));
  EXPECT_GT(t.dissipated_dashpot, 0.0);
}

TEST(TangentialLaw, CarrySpringKeepsLengthAndFollowsRotation) {
  const Vec3 s(0.0, 0.3, 0.0), n0(1, 0, 0);
  const Mat3 q = rotation(Vec3(0, 0, 1), 0.2);
  const Vec3 moved = carry_spring(s, q * n0, 0.0);
  EXPECT_NEAR(moved.norm(), s.norm(), 1e-15);
  EXPECT_NEAR((moved - q * s).norm(), 0.0, 1e-15); // rotation in the plane of n and s: exact
  const Vec3 twisted = carry_spring(s, n0, 0.1);
  EXPECT_NEAR((twisted - rotation(n0, 0.1) * s).norm(), 0.0, 1e-15);
}

/// A sliding contact inside the engine: pressed pair, large tangential relative velocity.
TEST(ContactTable, SlidingContactForceEqualsMuTimesNormalForce) {
  Config cfg;
  System s;
  s.box.length = Vec3::Constant(20.0);
  // Overlap 5e-4: F_n = 100, mu F_n = 30 < K_t |v_t| t = 57143 * 2 * 5e-4 after 5 steps.
  s.add(Vec3(-0.99975, 0, 0), Vec3(0, -1.0, 0), Vec3::Zero(), 1.0, 1.0);
  s.add(Vec3(0.99975, 0, 0), Vec3(0, 1.0, 0), Vec3::Zero(), 1.0, 1.0);
  Simulation sim(cfg, s);
  for (int k = 0; k < 5; ++k)
    sim.step();
  struct Check : ContactObserver {
    int n = 0;
    double ft = 0, fn = 0;
    Vec3 dir = Vec3::Zero();
    void sample(const ContactSample& c) override {
      ++n;
      ft = c.tangential.norm();
      fn = std::abs(c.fn_total);
      dir = c.tangential.normalized();
    }
  } check;
  sim.sample_contacts(check);
  ASSERT_EQ(check.n, 1);
  EXPECT_NEAR(check.ft, cfg.contact.mu * check.fn, 1e-12 * check.fn);
  EXPECT_GT(check.dir.y(), 0.999); // particle 0 is dragged along +y by particle 1
  // The torques spin both particles the same way (opposite tangential forces, opposite arms).
  EXPECT_GT(sim.torque(0).z(), 0.0);
  EXPECT_GT(sim.torque(1).z(), 0.0);
  EXPECT_NEAR(sim.torque(0).z(), sim.torque(1).z(), 1e-12 * std::abs(sim.torque(0).z()));
}

/// The tangential dashpot inside the engine: two very heavy spheres (forces do not change their
/// velocities or spins) pressed together, sliding past each other with known velocities and
/// spins, tangential damping on and no slip. The contact-point velocity of j relative to i is
/// v = u_j - u_i - (a_i w_i + a_j w_j) x n (arms a = R - Delta/2), its tangential part
/// v_t = v - (v.n) n, and the tangential force on j is -K_t s - eta_t v_t (on i the opposite),
/// with s the stored spring. The engine evaluates the dashpot with velocities predicted for the
/// evaluation time, u + dt/2 F/m, which differ from u by F dt / (2 m) ~ 1e-16 here.
TEST(ContactTable, TangentialDashpotForceIsSpringPlusEtaTimesVelocity) {
  Config cfg;
  cfg.contact.mu = 1e6; // no slip
  cfg.contact.tangential_damping = 40.0;
  const double heavy = 1e14, dt = cfg.dt;
  const Vec3 u0(0.01, -0.5, 0.1), u1(-0.01, 0.5, -0.1); // approaching slowly, sliding in y, z
  const Vec3 w0(0.0, 0.2, 0.3), w1(0.1, 0.0, -0.2);
  System s;
  s.box.length = Vec3::Constant(20.0);
  s.add(Vec3(-0.99975, 0, 0), u0, w0, 1.0, heavy);
  s.add(Vec3(0.99975, 0, 0), u1, w1, 1.0, heavy);
  Simulation sim(cfg, s);
  struct Last : ContactObserver {
    int n = 0;
    ContactSample c;
    void sample(const ContactSample& x) override {
      ++n;
      c = x;
    }
  };
  const double kt = cfg.contact.kt_ratio * cfg.contact.kn; // R_pair = 1
  for (int k = 1; k <= 20; ++k) {
    sim.step();
    Last last;
    sim.sample_contacts(last);
    ASSERT_EQ(last.n, 1);
    const ContactSample& c = last.c;
    const System& sys = sim.system();
    ASSERT_NEAR((sys.velocity[1] - u1).norm(), 0.0, 1e-12); // heavy: motion unchanged
    ASSERT_NEAR((sys.spin[0] - w0).norm(), 0.0, 1e-12);
    const double arm = 1.0 - 0.5 * c.overlap;
    const Vec3 v = u1 - u0 - (arm * w0 + arm * w1).cross(c.normal);
    const Vec3 vt = v - v.dot(c.normal) * c.normal;
    const Vec3 on_j = -kt * c.spring - cfg.contact.tangential_damping * vt;
    // The tangential force on j from the contact (the sample's force is on i from j), and the
    // tangential part of the total force on particle 1, the contact's only force; to round-off
    // (1e-9 with margin: the normal is recomputed from the stored branch, the predicted
    // velocities differ from u by 1e-16), while a missing or halved dashpot is off by > 0.1.
    EXPECT_NEAR((-c.tangential - on_j).norm(), 0.0, 1e-9 * on_j.norm()) << "step " << k;
    const Vec3 f1 = sim.force(1);
    EXPECT_NEAR((f1 - f1.dot(c.normal) * c.normal - on_j).norm(), 0.0, 1e-9 * on_j.norm());
    // The spring itself: it grows by v_t dt per step (plus the evaluation at t = 0) while its
    // direction turns only slowly, so |s| = (k + 1) |v_t| dt to the O(|w| k dt) twist and tilt
    // of the contact frame over the run (< 1e-2 relative: the bound is loose on purpose).
    EXPECT_NEAR(c.spring.norm(), double(k + 1) * vt.norm() * dt,
                1e-2 * double(k + 1) * vt.norm() * dt);
    EXPECT_GT((cfg.contact.tangential_damping * vt).norm(), 0.2 * on_j.norm());
  }
}

/// Very heavy spheres (forces do not change their motion) in contact; build a spring by a
/// short relative slide, then prescribe a rigid rotation Omega before every step (velocities
/// Omega x x_i, spins Omega). With mid-overlap arms the tangential relative velocity of the
/// contact points of a rigid motion is zero, so the carried spring keeps its length and turns
/// with the pair: s(t) = exp(Omega t) s0.
double rotate_pair(double spin_about_normal, const Vec3& extra, double t_end, Vec3* s0_out,
                   Vec3* s_out, Vec3* n_out) {
  Config cfg;
  cfg.contact.mu = 1e6; // no slip
  cfg.dt = 1e-5;
  const double heavy = 1e14;
  System s;
  s.box.length = Vec3::Constant(20.0);
  s.add(Vec3(-0.995, 0, 0), Vec3(0, -0.5, 0), Vec3::Zero(), 1.0, heavy);
  s.add(Vec3(0.995, 0, 0), Vec3(0, 0.5, 0), Vec3::Zero(), 1.0, heavy);
  Simulation sim(cfg, s);
  for (int k = 0; k < 100; ++k)
    sim.step();
  *s0_out = sim.contacts().find(0, 1)->spring;
  const Vec3 n0 = (sim.system().position[1] - sim.system().position[0]).normalized();
  const Vec3 omega = spin_about_normal * n0 + extra;
  *n_out = omega;
  const double t0 = sim.time();
  while (sim.time() < t0 + t_end - 0.5 * cfg.dt) {
    for (std::size_t i = 0; i < 2; ++i) {
      sim.set_velocity(i, omega.cross(sim.system().position[i]));
      sim.set_spin(i, omega);
    }
    sim.step();
  }
  const StoredContact* st = sim.contacts().find(0, 1);
  EXPECT_TRUE(st != nullptr);
  *s_out = st->spring;
  return sim.time() - t0;
}

TEST(ContactTable, RigidlyRotatingPairKeepsSpring) {
  Vec3 s0, s1, twist, tilted;
  // Spin about the normal only (twist): exact up to round-off.
  double t = rotate_pair(3.0, Vec3::Zero(), 0.1, &s0, &s1, &twist);
  ASSERT_GT(s0.norm(), 5e-4);
  EXPECT_NEAR(s1.norm(), s0.norm(), 1e-12 * s0.norm());
  EXPECT_NEAR((s1 - rotation(twist.normalized(), twist.norm() * t) * s0).norm(), 0.0,
              1e-10 * s0.norm());
  // Tilted rotation (the normal turns by 0.05 rad, the twist is 0.1 rad). Velocities prescribed
  // at the start of each step lag the rotating contact frame by O(dt): sum |v_t| dt is at most
  // |Omega|^2 r t dt = 2.5e-6 = 2.5e-3 |s0|; bound the change at twice that.
  t = rotate_pair(1.0, Vec3(0, 0, 0.5), 0.1, &s0, &s1, &tilted);
  std::printf("rigid rotation: |s0| = %.9e, |s| = %.9e\n", s0.norm(), s1.norm());
  EXPECT_NEAR(s1.norm(), s0.norm(), 5e-3 * s0.norm());
  EXPECT_NEAR((s1 - rotation(tilted.normalized(), tilted.norm() * t) * s0).norm(), 0.0,
              1e-2 * s0.norm());
}

/// Two identical pairs, one straddling the top z face and moving up through it (both of its
/// particles cross: Lees–Edwards images, list rebuilds), one in the interior that does not
/// cross. Under SLLOD the two pairs see the same relative motion, so the crossing contact
/// keeps its identity and birth time and carries exactly the spring of the interior one.
TEST(ContactTable, ContactSurvivesBoundaryCrossingsAndRebuilds) {
  Config cfg;
  cfg.shear = steady_shear(0.05);
  cfg.contact.mu = 1e6;
  const double heavy = 1e14, L = 10.0;
  System s;
  s.box.length = Vec3::Constant(L);
  const Vec3 d(-std::sqrt(1.99 * 1.99 - 0.01), 0.0, 0.1); // branch 0 -> 1, overlap 0.01
  const Vec3 u(0.05, 0.0, 2.0);
  const Vec3 a(2.0, 0.0, 0.5 * L - 0.3), b(2.0, 3.5, -0.3);
  s.add(a, u, Vec3::Zero(), 1.0, heavy);
  s.add(a + d, u, Vec3::Zero(), 1.0, heavy);
  s.add(b, u, Vec3::Zero(), 1.0, heavy);
  s.add(b + d, u, Vec3::Zero(), 1.0, heavy);
  Simulation sim(cfg, s);
  ASSERT_EQ(sim.contacts().active(), 2u);
  for (int k = 0; k < 20000; ++k) // up 4 units in t = 2
    sim.step();
  const std::optional<ContactState> cross = sim.contact_state(0, 1);
  const std::optional<ContactState> inner = sim.contact_state(2, 3);
  ASSERT_TRUE(cross && inner);
  EXPECT_EQ(cross->birth_time, 0.0);
  EXPECT_GT(sim.neighbours().builds(), 3u);
  EXPECT_LT(sim.system().position[0].z(), 0.0); // both particles of the pair have crossed
  EXPECT_LT(sim.system().position[1].z(), 0.0);
  EXPECT_GT(sim.system().position[2].z(), 0.0); // the interior pair has not
  EXPECT_EQ(sim.observables().formed, 2u);
  EXPECT_EQ(sim.observables().broken, 0u);
  ASSERT_GT(inner->spring.norm(), 1e-5);
  EXPECT_NEAR((cross->spring - inner->spring).norm(), 0.0, 1e-9 * inner->spring.norm());
  EXPECT_NEAR(cross->fn_total, inner->fn_total, 1e-9 * inner->fn_total);
}

} // namespace
} // namespace enduring::dem
