// The built-in Jaumann-Maxwell material (fem/maxwell.hpp) at one point: the consistent
// tangent against finite differences, exact relaxation at rest for any step, stress carried by
// rigid spin without change of its invariants, and steady simple shear against the
// corotational viscometric law sigma_xz = G tau gamma / (1 + (tau gamma)^2).
#include "fem/maxwell.hpp"

#include "common/error.hpp"

#include <gtest/gtest.h>

#include <cmath>

using namespace enduring;
using namespace enduring::fem;

namespace {

MaxwellParameters constant_tau(double G, double tau) {
  MaxwellParameters p;
  p.shear_modulus = G;
  p.relaxation_time = tau;
  return p;
}

Mat3 simple_shear(double rate) { // velocity rate z e_x: L_xz = rate
  Mat3 L = Mat3::Zero();
  L(0, 2) = rate;
  return L;
}

// Steps a state with constant L and returns the committed stress.
Mat3 drive(const Material& m, MaterialState& s, const Mat3& L, double dt, int steps) {
  for (int n = 0; n < steps; ++n) {
    m.step(s, L, dt, false);
    s.commit();
  }
  return s.stress();
}

} // namespace

TEST(JaumannMaxwell, TangentMatchesFiniteDifferences) {
  for (auto relaxation :
       {MaxwellParameters::Relaxation::constant, MaxwellParameters::Relaxation::rate}) {
    MaxwellParameters p = constant_tau(2.0, 0.7);
    p.relaxation = relaxation;
    p.c_s = 0.4;
    p.regularization_rate = 1e-3;
    const JaumannMaxwell m(p);
    auto s = m.create_state();
    Mat3 L0;
    L0 << 0.1, 0.5, -0.3, 0.2, -0.2, 0.4, 0.7, 0.1, 0.1;
    drive(m, *s, L0, 0.05, 7); // a stressed, non-coaxial state
    Mat3 L;
    L << 0.3, -0.2, 0.6, 0.9, 0.1, -0.5, 0.2, 0.4, -0.4;
    const double dt = 0.3;
    const Tangent C = m.step(*s, L, dt, false).tangent;
    const double h = 1e-6;
    double worst = 0.0;
    for (int k = 0; k < 9; ++k) {
      Mat3 Lp = L, Lm = L;
      Lp(k / 3, k % 3) += h;
      Lm(k / 3, k % 3) -= h;
      const Mat3 fd =
          (m.step(*s, Lp, dt, false).stress - m.step(*s, Lm, dt, false).stress) / (2 * h);
      for (int i = 0; i < 9; ++i)
        worst = std::max(worst, std::abs(fd(i / 3, i % 3) - C(i, k)));
    }
    EXPECT_LT(worst, 1e-8 * C.norm());
  }
}

TEST(JaumannMaxwell, TrialStateUntilCommit) {
  const JaumannMaxwell m(constant_tau(1.0, 1.0));
  auto s = m.create_state();
  const Mat3 first = m.step(*s, simple_shear(0.2), 0.1, false).stress;
  EXPECT_EQ(s->stress(), Mat3::Zero());
  EXPECT_EQ(m.step(*s, simple_shear(0.2), 0.1, false).stress, first); // steps from committed
  s->revert();
  s->commit();
  EXPECT_EQ(s->stress(), Mat3::Zero());
  m.step(*s, simple_shear(0.2), 0.1, false);
  s->commit();
  EXPECT_EQ(s->stress(), first);
}

TEST(JaumannMaxwell, RelaxesExactlyAtRestForAnyStep) {
  const double tau = 0.8;
  const JaumannMaxwell m(constant_tau(1.5, tau));
  auto s = m.create_state();
  const Mat3 s0 = drive(m, *s, simple_shear(0.3), 0.01, 200);
  for (double dt : {1e-3, 0.1, 2.0}) {
    const Mat3 before = s->stress();
    const Mat3 after = drive(m, *s, Mat3::Zero(), dt, 3);
    EXPECT_LT((after - std::exp(-3 * dt / tau) * before).norm(), 1e-15 * s0.norm());
  }
}

TEST(JaumannMaxwell, RigidSpinRotatesStressExactly) {
  const double tau = 2.0, dt = 0.05;
  const JaumannMaxwell m(constant_tau(1.0, tau));
  auto s = m.create_state();
  const Mat3 s0 = drive(m, *s, simple_shear(0.4), 0.01, 300);
  Mat3 W = Mat3::Zero(); // spin 1.3 about an oblique axis
  const Vec3 w = Vec3(0.3, -0.5, 0.8).normalized() * 1.3;
  W << 0, -w.z(), w.y(), w.z(), 0, -w.x(), -w.y(), w.x(), 0;
  const int steps = 400;
  const Mat3 s1 = drive(m, *s, W, dt, steps);
  const double a = std::exp(-steps * dt / tau);
  Eigen::SelfAdjointEigenSolver<Mat3> e0(s0), e1(s1);
  EXPECT_LT((e1.eigenvalues() - a * e0.eigenvalues()).norm(), 1e-13 * s0.norm());
  EXPECT_GT((s1 - a * s0).norm(), 0.1 * a * s0.norm()); // it did rotate
}

TEST(JaumannMaxwell, SteadySimpleShearIsViscometric) {
  // Corotational Maxwell in steady simple shear: sigma_xz = G tau g / (1 + (tau g)^2),
  // sigma_xx = -sigma_zz = G (tau g)^2 / (1 + (tau g)^2). The Strang splitting's fixed point
  // differs from it at O((dt/tau)^2 Wi^2).
  const double G = 1.0, tau = 1.0;
  const JaumannMaxwell m(constant_tau(G, tau));
  for (double wi : {0.01, 0.3, 1.0}) {
    auto s = m.create_state();
    const double dt = 0.02 * tau;
    const Mat3 sigma = drive(m, *s, simple_shear(wi / tau), dt, 3000);
    const double xz = G * wi / (1 + wi * wi), xx = G * wi * wi / (1 + wi * wi);
    EXPECT_NEAR(sigma(0, 2), xz, 1e-4 * xz) << "Wi " << wi;
    EXPECT_NEAR(sigma(0, 0), xx, 1e-4 * xz) << "Wi " << wi;
    EXPECT_NEAR(sigma(2, 2), -xx, 1e-4 * xz) << "Wi " << wi;
    EXPECT_NEAR(sigma(1, 1), 0.0, 1e-14);
  }
}

TEST(JaumannMaxwell, RateDependentRelaxationTimeFollowsEq23) {
  // tau = c_s / gamma_eq: in steady simple shear tau gamma = c_s, so the steady shear stress
  // is G c_s / (1 + c_s^2) whatever the rate (Eq. 23's rate independence).
  MaxwellParameters p;
  p.relaxation = MaxwellParameters::Relaxation::rate;
  p.c_s = 0.3;
  p.regularization_rate = 1e-9;
  const JaumannMaxwell m(p);
  for (double rate : {0.01, 0.1}) {
    auto s = m.create_state();
    const Mat3 sigma = drive(m, *s, simple_shear(rate), 0.02 * p.c_s / rate, 3000);
    EXPECT_NEAR(sigma(0, 2), p.c_s / (1 + p.c_s * p.c_s), 1e-5);
  }
}

TEST(JaumannMaxwell, RejectsNonPositiveParameters) {
  MaxwellParameters p;
  p.shear_modulus = -1.0;
  EXPECT_THROW(JaumannMaxwell{p}, InputError);
  p = MaxwellParameters{};
  p.relaxation_time = 0.0;
  EXPECT_THROW(JaumannMaxwell{p}, InputError);
}
