// The age-spectrum law against closed forms (docs/theory.md): exact relaxation, the per-cohort
// power law of Eqs. 24-28, Jaumann start-up in simple shear, objectivity, the consistent
// tangent, time-step convergence and the tension clamp.
#include "common/error.hpp"
#include "coupling/law.hpp"
#include "law_fixtures.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

using namespace enduring;
using namespace enduring::law;
using namespace enduring::law::testing;

namespace {

const Mat3 stressed = (Mat3() << -3.0, 0.4, 0.7, 0.4, -2.0, -0.2, 0.7, -0.2, -2.5).finished();

double advance(const Law& law, State& s, const Mat3& L, double dt, double T, bool perturbed) {
  const auto n = static_cast<int>(std::lround(T / dt));
  for (int i = 0; i < n; ++i)
    law.step(s, L, dt, perturbed);
  return n * dt;
}

/// The stretching of the loaded single-cohort tests (no spin).
const Mat3 stretching = (Mat3() << 0.2, 0.05, 0.0, 0.05, -0.1, 0.03, 0.0, 0.03, -0.1).finished();

/// One cohort of n0 contacts carrying `stressed`, loaded by D at constant rates rg, rs with
/// stiffness 2 G I_sym: S' = 2 G n0 e^{-rg t} D - rs S, so S = e^{-rs t} S0 + 2 G n0 D (e^{-rs t}
/// - e^{-rg t}) / (rg - rs). Steps the law to t = 10 at dt and returns the relative error.
double loaded_cohort_error(const Law& law, double rg, double rs, double G, double n0, double dt,
                           State* out = nullptr) {
  State s = law.initial_state();
  law.add_cohort(s, n0, 0.0, stressed);
  const double t = advance(law, s, stretching, dt, 10.0, false);
  const Mat3 exact = std::exp(-rs * t) * stressed + 2.0 * G * n0 *
                                                        (std::exp(-rs * t) - std::exp(-rg * t)) /
                                                        (rg - rs) * stretching;
  if (out)
    *out = s;
  return relative(law.stress(s), exact);
}

} // namespace

TEST(Relaxation, ConstantRatesAreExactForAnyStep) {
  const double rg = 0.3, rs = 0.7;
  const Law law(single_bin(rg, rs));
  for (double dt : {1e-3, 0.1, 1.0, 2.5, 10.0}) {
    State s = law.initial_state();
    law.add_cohort(s, 2.0, 0.0, stressed);
    const double t = advance(law, s, Mat3::Zero(), dt, 10.0, false);
    const double e = relative(law.stress(s), std::exp(-rs * t) * stressed);
    std::printf("constant rates, dt %g: relative error %.2e\n", dt, e);
    EXPECT_LT(e, 1e-12) << "dt " << dt;
    EXPECT_NEAR(s.cohorts[0].n / (2.0 * std::exp(-rg * t)), 1.0, 1e-12) << "dt " << dt;
  }
}

TEST(Relaxation, ConstantRatesWithLoadingAreExactForAnyStep) {
  // S' = 2 G n0 e^{-rg t} D - rs S (no spin): S = e^{-rs t} S0 + 2 G n0 D (e^{-rs t} -
  // e^{-rg t}) / (rg - rs).
  const double rg = 0.3, rs = 0.7, G = 1.5, n0 = 2.0;
  const Law law(single_bin(rg, rs, G));
  for (double dt : {1e-3, 0.1, 1.0, 10.0}) {
    const double e = loaded_cohort_error(law, rg, rs, G, n0, dt);
    std::printf("constant rates with loading, dt %g: relative error %.2e\n", dt, e);
    EXPECT_LT(e, 1e-12) << "dt " << dt;
  }
}

TEST(Relaxation, CollisionalPressureAndFastUnloadingAreExactForAnyStep) {
  // The loading -q gamma_dot_eq I of a short bin adds to 2 G D (no spin, gamma_dot_eq constant):
  // S = e^{-rs t} S0 + n0 (2 G D - q gd I)(e^{-rs t} - e^{-rg t})/(rg - rs). Also with a stress
  // rate 1e5 times the population rate (a bin in local equilibrium: e^{-rs dt} underflows, the
  // step's loading factor must not become 0 * inf).
  const double rg = 0.3, G = 1.5, n0 = 2.0, q = 0.8;
  const Mat3 L = (Mat3() << 0.2, 0.05, 0.0, 0.05, -0.1, 0.03, 0.0, 0.03, -0.1).finished();
  for (double rs : {0.7, 3e4}) {
    Parameters p = single_bin(rg, rs, G);
    p.pressure_rate = {q};
    p.shear_rate_min = 0.0;
    const Law law(p);
    const double gd = equivalent_shear_rate(sym(L), 0.0);
    for (double dt : {1e-3, 0.1, 1.0, 10.0}) {
      State s = law.initial_state();
      law.add_cohort(s, n0, 0.0, stressed);
      const double t = advance(law, s, L, dt, 10.0, false);
      const Mat3 load = 2.0 * G * L - q * gd * Mat3::Identity();
      const Mat3 exact = std::exp(-rs * t) * stressed +
                         n0 * (std::exp(-rs * t) - std::exp(-rg * t)) / (rg - rs) * load;
      const double e = relative(law.stress(s), exact);
      std::printf("collisional pressure, rs %g, dt %g: relative error %.2e\n", rs, dt, e);
      EXPECT_LT(e, 1e-12) << "rs " << rs << " dt " << dt;
    }
  }
}

TEST(Relaxation, LongAgeStressWeissenbergNumberIsExactForAnyStep) {
  // A long-age cohort (one long bin from age 1) under a stretching without spin: population at
  // gd/c_s, stress at gd/c_S (c_S != c_s), constant rates: the closed form above with
  // rg = gd/c_s, rs = gd/c_S. With c_S unset (0) the stress follows gd/c_s.
  const double G = 0.7, n0 = 1.5, c_s = 2.0;
  const Mat3 L = (Mat3() << 0.3, 0.0, 0.1, 0.0, -0.1, 0.0, 0.1, 0.0, -0.2).finished();
  for (double c_S : {0.5, 0.0}) {
    Parameters p = single_bin(0.0, 0.0, G);
    p.partition = AgePartition({1.0});
    p.long_bins = 1;
    p.shear_rate_min = 0.0;
    p.c_s = c_s;
    p.c_S = c_S;
    p.stiffness_scale = {G, G};
    p.fabric = {Fabric{}, Fabric{}};
    const Law law(p);
    const double gd = equivalent_shear_rate(sym(L), 0.0), rg = gd / c_s;
    const double rs = gd / (c_S > 0.0 ? c_S : c_s);
    for (double dt : {1e-3, 0.1, 1.0, 10.0}) {
      State s = law.initial_state();
      law.add_cohort(s, n0, 2.0, stressed);
      const double t = advance(law, s, L, dt, 10.0, false);
      const Mat3 exact =
          std::exp(-rs * t) * stressed +
          2.0 * G * n0 * L *
              (std::abs(rg - rs) > 0.0 ? (std::exp(-rs * t) - std::exp(-rg * t)) / (rg - rs)
                                       : t * std::exp(-rs * t));
      const double e = relative(law.stress(s), exact);
      std::printf("long-age c_S %g, dt %g: relative error %.2e\n", c_S, dt, e);
      EXPECT_LT(e, 1e-12) << "c_S " << c_S << " dt " << dt;
    }
  }
}

TEST(Relaxation, SlowRatesGivePerCohortPowerLawForAnyStep) {
  // A long-age cohort of age a_s at the stop, perturbed, gamma_dot_min = 0: 1/tau_g = c_p/a and
  // 1/tau_S = (c_p - c_f)/a (Eqs. 24-25), so S = S_s (a_s/(a_s + t))^{c_l}, n ~ (...)^{c_p}.
  Parameters p = single_bin(0.0, 0.0);
  p.partition = AgePartition({1.0});
  p.long_bins = 1;
  p.shear_rate_min = 0.0;
  p.c_p = 0.35;
  p.c_f = 0.12;
  p.stiffness_scale = {1.0, 1.0};
  p.fabric = {Fabric{}, Fabric{}};
  const Law law(p);
  const double a_s = 2.5;
  for (double dt : {1e-3, 0.1, 1.0, 7.0, 50.0}) {
    State s = law.initial_state();
    law.add_cohort(s, 1.0, a_s, stressed);
    const double t = advance(law, s, Mat3::Zero(), dt, 100.0, true);
    const double ratio = a_s / (a_s + t);
    const double e = relative(law.stress(s), std::pow(ratio, p.c_l()) * stressed);
    std::printf("power law, dt %g: relative error %.2e\n", dt, e);
    EXPECT_LT(e, 1e-12) << dt;
    EXPECT_NEAR(s.cohorts[0].n / std::pow(ratio, p.c_p), 1.0, 1e-12) << dt;
  }
}

namespace {

// Closed forms of one isotropic cohort, sigma' - W sigma + sigma W = 2 G D - sigma gamma_dot/c_s,
// in start-up of simple shear v_x = gamma_dot z (docs/theory.md, "Jaumann start-up").
double shear_stress(double G, double cs, double g) {
  return G * cs / (1 + cs * cs) * (1 - std::exp(-g / cs) * (std::cos(g) - cs * std::sin(g)));
}
double first_normal_difference(double G, double cs, double g) {
  return 2 * G * cs / (1 + cs * cs) * (cs - std::exp(-g / cs) * (cs * std::cos(g) + std::sin(g)));
}

struct StartupError {
  double shear = 0.0, normal = 0.0;
};

StartupError startup_error(double cs, double dt, double strain) {
  const double rate = 1.0, G = 1.3;
  const Law law(single_bin(0.0, rate / cs, G));
  State s = law.initial_state();
  law.add_cohort(s, 1.0, 0.0, Mat3::Zero());
  StartupError e;
  const auto n = static_cast<int>(std::lround(strain / (rate * dt)));
  for (int i = 1; i <= n; ++i) {
    law.step(s, shear(rate), dt, false);
    const Mat3 sigma = law.stress(s);
    const double g = rate * dt * i;
    e.shear = std::max(e.shear, std::abs(sigma(0, 2) - shear_stress(G, cs, g)));
    e.normal =
        std::max(e.normal, std::abs(sigma(0, 0) - sigma(2, 2) - first_normal_difference(G, cs, g)));
  }
  const double scale = G * cs / (1 + cs * cs);
  e.shear /= scale;
  e.normal /= scale;
  return e;
}

} // namespace

TEST(Jaumann, StartUpInSimpleShearMatchesClosedFormAtSecondOrder) {
  for (double cs : {0.5, 2.0, 8.0}) {
    const double strain = 30.0;
    const StartupError coarse = startup_error(cs, 0.04, strain);
    const StartupError fine = startup_error(cs, 0.02, strain);
    const StartupError finer = startup_error(cs, 0.01, strain);
    const double order_shear = std::log2(fine.shear / finer.shear);
    const double order_normal = std::log2(fine.normal / finer.normal);
    std::printf("c_s %4.1f: max error / (G c_s/(1+c_s^2)) at dt 0.04, 0.02, 0.01: shear %.3e "
                "%.3e %.3e, N1 %.3e %.3e %.3e; orders %.3f %.3f\n",
                cs, coarse.shear, fine.shear, finer.shear, coarse.normal, fine.normal, finer.normal,
                order_shear, order_normal);
    EXPECT_NEAR(order_shear, 2.0, 0.1) << cs;
    EXPECT_NEAR(order_normal, 2.0, 0.1) << cs;
    EXPECT_LT(finer.shear, 5e-5) << cs;
    EXPECT_LT(finer.normal, 2e-4) << cs;
  }
}

TEST(Jaumann, NormalStressDifferenceHasTheSignOfTheSpin) {
  // Steady state: sigma_xz = G c_s/(1+c_s^2) > 0 and N1 = c_s * 2 sigma_xz > 0 for gamma_dot > 0
  // (a wrong spin sign gives N1 < 0 with the same sigma_xz).
  const double cs = 1.5, G = 1.0;
  const Law law(single_bin(0.0, 1.0 / cs, G));
  State s = law.initial_state();
  law.add_cohort(s, 1.0, 0.0, Mat3::Zero());
  advance(law, s, shear(1.0), 0.002, 60.0, false);
  const Mat3 sigma = law.stress(s);
  EXPECT_NEAR(sigma(0, 2), G * cs / (1 + cs * cs), 1e-5);
  EXPECT_NEAR(sigma(0, 0) - sigma(2, 2), 2 * G * cs * cs / (1 + cs * cs), 1e-5);
  EXPECT_GT(sigma(0, 0) - sigma(2, 2), 0.0);
}

TEST(GreenNaghdi, StartUpHasNoJaumannOscillation) {
  // Same single cohort, c_s = 8: Jaumann overshoots to ~G at gamma ~ pi/2 and settles at
  // G c_s/(1+c_s^2); Green-Naghdi's spin vanishes in steady shear, so sigma_xz rises
  // monotonically to the unrotated Maxwell value G c_s (docs/theory.md, Sec. 7).
  const double cs = 8.0, G = 1.0, dt = 0.01;
  for (ObjectiveRate rate : {ObjectiveRate::jaumann, ObjectiveRate::green_naghdi}) {
    Parameters p = single_bin(0.0, 1.0 / cs, G);
    p.objective_rate = rate;
    const Law law(p);
    State s = law.initial_state();
    law.add_cohort(s, 1.0, 0.0, Mat3::Zero());
    bool monotonic = true;
    double previous = 0.0;
    for (int i = 0; i < 20000; ++i) {
      law.step(s, shear(1.0), dt, false);
      const double sxz = law.stress(s)(0, 2);
      monotonic = monotonic && sxz >= previous;
      previous = sxz;
    }
    if (rate == ObjectiveRate::jaumann) {
      EXPECT_FALSE(monotonic);
      EXPECT_NEAR(previous, G * cs / (1 + cs * cs), 1e-4);
    } else {
      EXPECT_TRUE(monotonic);
      EXPECT_NEAR(previous, G * cs, 1e-3 * G * cs);
    }
  }
}

namespace {

/// sigma(t) of the full law under a varied history (shear, reversal, stop, perturbed rest,
/// extension), optionally with a superposed rigid rotation Q(t) = exp(t Omega).
std::vector<Mat3> history(const Law& law, const State& start, const Mat3& Omega, double dt,
                          std::vector<Mat3>* rotations) {
  State s = start;
  std::vector<Mat3> out;
  const double T = 6.0;
  const auto n = static_cast<int>(std::lround(T / dt));
  for (int i = 0; i < n; ++i) {
    const double t = (i + 0.5) * dt;
    Mat3 L = shear(0.3 * std::sin(2.0 * t) + (t < 2.0 ? 0.1 : 0.0));
    if (t > 4.0)
      L = Mat3::Zero();
    if (t > 5.0)
      L.diagonal() << 0.05, -0.02, -0.03;
    const bool perturbed = t > 4.0;
    const Mat3 Qmid = spin_rotation(Omega, t);
    const Mat3 Lrot = Qmid * L * Qmid.transpose() + Omega; // L' = Q L Q^T + Q' Q^T
    s.flow_frame = Qmid * start.flow_frame;
    law.step(s, Lrot, dt, perturbed);
    const Mat3 Qend = spin_rotation(Omega, (i + 1) * dt);
    out.push_back(law.stress(s));
    if (rotations)
      rotations->push_back(Qend);
  }
  return out;
}

State stressed_state(const Law& law) {
  State s = law.initial_state();
  advance(law, s, shear(0.2), 0.01, 20.0, false); // steady shear: a full spectrum of cohorts
  return s;
}

double objectivity_error(const Law& law, const Mat3& Omega, double dt) {
  const State start = stressed_state(law);
  const auto plain = history(law, start, Mat3::Zero(), dt, nullptr);
  std::vector<Mat3> Q;
  const auto turned = history(law, start, Omega, dt, &Q);
  double worst = 0.0;
  for (std::size_t i = 0; i < plain.size(); ++i)
    worst =
        std::max(worst, (turned[i] - Q[i] * plain[i] * Q[i].transpose()).norm() / plain[i].norm());
  return worst;
}

Mat3 spin_about(const Vec3& axis, double rate) {
  const Vec3 w = rate * axis.normalized();
  Mat3 W;
  W << 0, -w(2), w(1), w(2), 0, -w(0), -w(1), w(0), 0;
  return W;
}

} // namespace

TEST(Objectivity, RotationAboutTheVorticityAxisIsExact) {
  // The Couette case: the flow frame turns about the vorticity axis. Jaumann: exactly rotated.
  const Law law(full_law());
  for (double dt : {0.01, 0.05}) {
    const double e = objectivity_error(law, spin_about(Vec3(0, 1, 0), 0.7), dt);
    std::printf("Jaumann, rotation about the vorticity axis, dt %.2f: max relative error %.2e\n",
                dt, e);
    EXPECT_LT(e, 1e-12) << dt;
  }
}

TEST(Objectivity, AnyRotationConvergesAtSecondOrder) {
  for (ObjectiveRate rate : {ObjectiveRate::jaumann, ObjectiveRate::green_naghdi}) {
    const Law law(full_law(rate));
    const Mat3 Omega = spin_about(Vec3(1, 2, 0.5), 0.8);
    const double coarse = objectivity_error(law, Omega, 0.02);
    const double fine = objectivity_error(law, Omega, 0.01);
    std::printf("%s, rotation about (1,2,0.5): errors %.3e %.3e, order %.2f\n",
                to_string(rate).c_str(), coarse, fine, std::log2(coarse / fine));
    EXPECT_GT(std::log2(coarse / fine), 1.8);
    EXPECT_LT(fine, 1e-3);
  }
}

TEST(Objectivity, GreenNaghdiRotationAboutTheVorticityAxisIsRotatedToStepOrder) {
  const Law law(full_law(ObjectiveRate::green_naghdi));
  EXPECT_LT(objectivity_error(law, spin_about(Vec3(0, 1, 0), 0.7), 0.01), 1e-3);
}

namespace {

Mat6 finite_difference_tangent(const Law& law, const State& s, const Mat3& L, double dt,
                               bool perturbed) {
  Mat6 t;
  const double h = 1e-6;
  for (int k = 0; k < 6; ++k) {
    State plus = s, minus = s;
    const Mat3 E = mandel::basis(k);
    law.step(plus, L + h * E, dt, perturbed);
    law.step(minus, L - h * E, dt, perturbed);
    t.col(k) = mandel::vec(law.stress(plus) - law.stress(minus)) / (2 * h);
  }
  return t;
}

// The consistent tangent of law p from a stressed state against central differences, for a
// shear plus a general stretching, at rest and perturbed, at a small and a large step.
void expect_tangent_matches_finite_differences(const Parameters& p, const char* label) {
  const Law law(p);
  const State start = stressed_state(law);
  const Mat3 L = shear(0.2) + (Mat3() << 0.02, 0, 0, 0, -0.01, 0.01, 0, -0.01, -0.01).finished();
  for (bool perturbed : {false, true})
    for (double dt : {1e-3, 0.05}) {
      const Mat6 exact = law.tangent(start, L, dt, perturbed);
      const Mat6 fd = finite_difference_tangent(law, start, L, dt, perturbed);
      const double e = (exact - fd).norm() / exact.norm();
      std::printf("%s dt %.3f perturbed %d: |C - C_fd|/|C| = %.2e\n", label, dt, perturbed, e);
      EXPECT_LT(e, 1e-6) << dt << " " << perturbed;
    }
}

/// The full law with the clamp off (its kink would straddle a finite difference), dashpots and
/// collisional pressure: the base of the tangent tests of the optional loadings.
Parameters loaded_tangent_law() {
  Parameters p = full_law();
  p.tension_clamp = false;
  p.viscosity = 0.3;
  p.pressure_rate.assign(p.bins(), 0.02);
  return p;
}

} // namespace

TEST(Tangent, MatchesFiniteDifferences) {
  // The full law with the clamp off: in steady shear some cohorts sit on the clamp's kink,
  // where a finite difference straddles it (the active clamp is checked below).
  Parameters p = full_law();
  p.tension_clamp = false;
  expect_tangent_matches_finite_differences(p, "tangent");
}

TEST(Tangent, MatchesFiniteDifferencesWithTheUnloadingClosure) {
  // The same with a long-age stress Weissenberg number c_S != c_s (the long bins' d r_S/d gd
  // differs from d r_g/d gd), collisional pressure rates (loading through gamma_dot_eq) and a
  // short bin with fast unloading.
  Parameters p = full_law();
  p.tension_clamp = false;
  p.c_S = 0.7 * p.c_s;
  p.pressure_rate.assign(p.bins(), 0.0);
  for (std::size_t k = 0; k < p.bins(); ++k)
    p.pressure_rate[k] = 0.05 * double(k % 4);
  p.stress_rate[3] = 500.0;
  expect_tangent_matches_finite_differences(p, "tangent (c_S, q_k)");
}

TEST(Tangent, IncludesTheActiveTensionClamp) {
  // Isotropic cohort loaded in extension: the clamp is active and its derivative counts.
  Parameters p = single_bin(0.1, 0.2, 1.0);
  p.tension_clamp = true;
  const Law law(p);
  State s = law.initial_state();
  law.add_cohort(s, 1.0, 0.0, -Mat3::Identity());
  Mat3 L = Mat3::Zero();
  L.diagonal() << 0.8, -0.3, -0.5;
  L(0, 1) = 0.1;
  advance(law, s, L, 0.1, 3.0, false);
  State check = s;
  law.step(check, L, 0.1, false);
  ASSERT_GT(Eigen::SelfAdjointEigenSolver<Mat3>(-law.stress(check)).eigenvalues().minCoeff(),
            -1e-14);
  const Mat6 exact = law.tangent(s, L, 0.1, false);
  const Mat6 fd = finite_difference_tangent(law, s, L, 0.1, false);
  EXPECT_LT((exact - fd).norm() / exact.norm(), 1e-6);
}

TEST(TensionClamp, NoCohortCarriesTensionAlongItsContacts) {
  // Extension along x loads an isotropic cohort to sigma_xx > 0 without the clamp.
  Parameters p = single_bin(0.0, 0.5, 1.0);
  p.stiffness = StiffnessModel::fabric;
  p.fabric = {sheared_fabric(0.5)};
  p.tangential_ratio = 0.3;
  Mat3 L = Mat3::Zero();
  L.diagonal() << 0.5, -0.1, -0.4;
  L(0, 2) = 0.3;
  const std::vector<Vec3> directions = {Vec3(1, 0, 0),  Vec3(0, 1, 0), Vec3(0, 0, 1),
                                        Vec3(1, 0, -1), Vec3(1, 0, 1), Vec3(1, 0, -0.3),
                                        Vec3(0, 1, 1),  Vec3(1, 1, -1)};
  for (bool clamp : {false, true}) {
    p.tension_clamp = clamp;
    const Law law(p);
    State s = law.initial_state();
    law.add_cohort(s, 1.0, 0.0, -0.05 * Mat3::Identity());
    double worst = -1e300;
    for (int i = 0; i < 200; ++i) {
      law.step(s, L, 0.02, false);
      const Mat3 sigma = law.stress(s);
      for (const Vec3& d : directions)
        worst = std::max(worst, d.normalized().dot(sigma * d.normalized()));
    }
    if (clamp)
      EXPECT_LE(worst, 1e-14);
    else
      EXPECT_GT(worst, 0.05); // the case would carry tension otherwise
  }
}

TEST(TensionClamp, ProjectionIsTheNearestCompressiveStress) {
  Mat3 S = (Mat3() << 0.3, 0.2, 0.0, 0.2, -1.0, 0.1, 0.0, 0.1, -0.5).finished();
  const Mat3 before = S;
  ASSERT_TRUE(project_compressive(S));
  Eigen::SelfAdjointEigenSolver<Mat3> e(before);
  const Vec3 l = e.eigenvalues().cwiseMin(0.0);
  EXPECT_LT((S - e.eigenvectors() * l.asDiagonal() * e.eigenvectors().transpose()).norm(), 1e-14);
  Mat3 compressive = -Mat3::Identity();
  EXPECT_FALSE(project_compressive(compressive));
}

namespace {

Mat3 oscillatory_final_stress(const Parameters& p, double dt, bool preload = false) {
  const Law law(p);
  State s = law.initial_state();
  if (preload)
    law.add_cohort(s, 1.0, 0.7, -Mat3::Identity());
  const double T = 4.0;
  const auto n = static_cast<int>(std::lround(T / dt));
  for (int i = 0; i < n; ++i) {
    // Exact mean of gamma_dot(t) = 0.1 + 0.4 sin(3 t) over the step.
    const double t0 = i * dt, t1 = (i + 1) * dt;
    const double mean = 0.1 + 0.4 * (std::cos(3 * t0) - std::cos(3 * t1)) / (3 * dt);
    law.step(s, shear(mean), dt, false);
  }
  return law.stress(s);
}

} // namespace

TEST(Convergence, OscillatoryShearWithRateDependentRatesIsSecondOrder) {
  // Long-age rates gamma_dot_eq/c_s change within every step; formation, onset stress and
  // loading all depend on the rate; cohorts merge in the short bin and cross its edge. Steps
  // divide the merge slots (half the short bin), so the grouping does not depend on dt.
  Parameters p = single_bin(0.0, 0.0);
  p.partition = AgePartition({0.5});
  p.long_bins = 1;
  p.population_rate = {0.4};
  p.stress_rate = {0.6};
  p.stiffness_scale = {1.0, 2.0};
  p.fabric = {Fabric{}, Fabric{}};
  p.c_s = 1.5;
  p.shear_rate_min = 0.05;
  p.formation_coefficient = 5.0;
  p.formation_rest = 0.5;
  p.onset_stress = -0.1 * Mat3::Identity();
  const Mat3 reference = oscillatory_final_stress(p, 1.0 / 3200, true);
  double previous = 0.0;
  for (double dt : {1.0 / 100, 1.0 / 200, 1.0 / 400}) {
    const double e = relative(oscillatory_final_stress(p, dt, true), reference);
    std::printf("oscillatory dt %.4f: relative error %.3e", dt, e);
    if (previous > 0.0) {
      std::printf(", order %.2f", std::log2(previous / e));
      EXPECT_GT(std::log2(previous / e), 1.8);
    }
    std::printf("\n");
    EXPECT_LT(e, 1e-4);
    previous = e;
  }
}

TEST(State, CutsStayFiniteWhenAPopulationDecaysToNothing) {
  // docs/theory.md 3.7: a bin that loses contacts far faster than stress leaves merged cohorts
  // whose population passes through the subnormal numbers (~1e-310) while their stress does
  // not; the cuts must split such a cohort by its totals, never by stress per contact (S/n =
  // inf gave NaN in the Couette cell's wall layer at gamma_dot ~ 7e3). Bin [0.03, 0.1) with
  // r_g from 8e3 to 1.4e4 (the population reaches 1e-308 near its upper edge, where the cuts
  // act, for some of them) against r_S = 1, steps of 1e-3 in steady shear: the stress stays
  // finite and every population >= 0. Without the fix the stress is NaN for some r_g.
  for (double rg = 8000.0; rg <= 14000.0; rg += 150.0) {
    Parameters p = full_law();
    p.cut_at_edges = true;
    p.population_rate[4] = rg;
    p.stress_rate[4] = 1.0;
    const Law law(p);
    State s = law.initial_state();
    advance(law, s, shear(0.2), 1e-3, 0.5, false);
    EXPECT_TRUE(law.stress(s).allFinite()) << "r_g " << rg;
    for (const Cohort& c : s.cohorts) {
      EXPECT_TRUE(c.S.allFinite() && c.T.allFinite() && std::isfinite(c.age)) << "r_g " << rg;
      EXPECT_GE(c.n, 0.0);
    }
  }
}

TEST(State, SpectrumSumsOntoThePartitionAndCohortsStayBounded) {
  const Law law(full_law());
  State s = law.initial_state();
  const auto capacity = s.cohorts.capacity();
  advance(law, s, shear(0.1), 0.01, 30.0, false);
  EXPECT_LE(s.cohorts.size(), 2 * law.parameters().bins());
  advance(law, s, Mat3::Zero(), 0.01, 10.0, true); // ages kept under perturbation
  EXPECT_LE(s.cohorts.size(), law.parameters().max_cohorts);
  EXPECT_EQ(s.cohorts.capacity(), capacity); // no reallocation
  const AgeTotals t = law.totals(s);
  EXPECT_LT(relative(t.total_S(), law.stress(s)), 1e-13);
  double n = 0.0;
  for (const Cohort& c : s.cohorts)
    n += c.n;
  EXPECT_NEAR(t.total_n(), n, 1e-12 * n);
  for (std::size_t i = 0; i + 1 < s.cohorts.size(); ++i)
    EXPECT_GE(s.cohorts[i].age, s.cohorts[i + 1].age);
}

namespace {

/// The same law in a time unit lambda times smaller (t' = lambda t): edges x lambda, rates and
/// gamma_dot_min / lambda, formation nu_1' = nu_1 lambda^(beta - 1), onset per unit rate x lambda;
/// stresses, stiffness scales (stress per unit strain) and q_k (stress per unit strain) unchanged.
Parameters in_time_unit(Parameters p, double lambda) {
  std::vector<double> edges;
  for (std::size_t k = 0; k + 1 < p.bins(); ++k)
    edges.push_back(p.partition.upper(k) * lambda);
  p.partition = AgePartition(edges);
  for (double& r : p.population_rate)
    r /= lambda;
  for (double& r : p.stress_rate)
    r /= lambda;
  p.shear_rate_min /= lambda;
  p.formation_rest /= lambda;
  p.formation_coefficient *= std::pow(lambda, p.formation_exponent - 1.0);
  p.onset_stress *= lambda;
  return p;
}

} // namespace

TEST(Merge, SlotDecisionsDoNotDependOnTheTimeUnit) {
  // Steps that divide the edges and slots put ages and birth times exactly on them, where a
  // round-off of the times flips a merge decision (docs/theory.md 3.7): the same schedule in
  // time units 1 and 7e-3 (fem/law_units converts to SI this way) must give the same stress.
  Parameters p = full_law();
  p.pressure_rate.assign(p.bins(), 0.02);
  p.formation_coefficient = 10.0;
  p.formation_exponent = 0.8;
  for (double unit : {7e-3, 1.0 / 3.0, 1e-3}) {
    const double lambda = 1.0 / unit;
    const Law a(p), b(in_time_unit(p, lambda));
    State sa = a.initial_state(), sb = b.initial_state();
    double worst = 0.0;
    std::size_t cohorts_a = 0, cohorts_b = 0;
    auto run = [&](const Mat3& L, double dt, int steps, bool perturbed) {
      for (int i = 0; i < steps; ++i) {
        a.step(sa, L, dt, perturbed);
        b.step(sb, L / lambda, dt * lambda, perturbed);
        worst = std::max(worst, relative(b.stress(sb), a.stress(sa)));
        cohorts_a += sa.cohorts.size();
        cohorts_b += sb.cohorts.size();
      }
    };
    run(shear(0.5), 1e-3, 3000, false);   // steady shear into the long bins
    run(shear(-0.25), 5e-4, 1000, false); // reversal at a step that halves the slots
    run(Mat3::Zero(), 1e-3, 1000, true);  // perturbed rest: long cohorts keep their ages
    std::printf("time unit %g: max relative stress difference %.2e, cohort-steps %zu vs %zu\n",
                unit, worst, cohorts_a, cohorts_b);
    EXPECT_LT(worst, 1e-10) << "time unit " << unit;
    EXPECT_EQ(cohorts_a, cohorts_b) << "time unit " << unit; // the same merges
  }
}

TEST(Viscosity, JaumannStartUpGainsEtaGammaDotFromTheFirstStep) {
  // One isotropic cohort with contact viscosity eta (docs/theory.md 3.3a): the dashpots add the
  // instantaneous 2 n eta D, so sigma_xz = (the Jaumann start-up closed form) + eta gamma_dot
  // from the first step on; N1 is unchanged up to the half-step turn of the dashpot stress.
  const double cs = 2.0, G = 1.3, eta = 0.37, rate = 1.0, dt = 0.005;
  Parameters p = single_bin(0.0, rate / cs, G);
  p.viscosity = eta;
  const Law law(p);
  State s = law.initial_state();
  law.add_cohort(s, 1.0, 0.0, Mat3::Zero());
  double shear_error = 0.0, normal_error = 0.0;
  for (int i = 1; i <= 2000; ++i) {
    law.step(s, shear(rate), dt, false);
    const Mat3 sigma = law.stress(s);
    const double g = rate * dt * i;
    shear_error =
        std::max(shear_error, std::abs(sigma(0, 2) - eta * rate - shear_stress(G, cs, g)));
    normal_error = std::max(
        normal_error, std::abs(sigma(0, 0) - sigma(2, 2) - first_normal_difference(G, cs, g)));
    if (i == 1) {
      EXPECT_NEAR(sigma(0, 2), eta * rate + shear_stress(G, cs, g), 1e-5);
    }
  }
  std::printf("viscous start-up (eta %.2f, dt %.3f): max error sigma_xz %.2e, N1 %.2e (of G "
              "c_s/(1+c_s^2) = %.2f)\n",
              eta, dt, shear_error, normal_error, G * cs / (1 + cs * cs));
  EXPECT_LT(shear_error, 1e-5); // the springs' step error (second order, see above)
  // N1: the dashpot stress of a step is reported at its end, turned by the step's second half
  // rotation exp(W dt/2) from the mid-step frame it was computed in (what makes it exactly
  // objective, next tests): 2 eta D turned by gamma_dot dt/4 has N1 = 2 eta gamma_dot
  // sin(gamma_dot dt/2) = eta gamma_dot^2 dt to first order, which vanishes with dt.
  EXPECT_LT(normal_error, eta * rate * rate * dt * 1.01 + 1e-4);
  EXPECT_GT(normal_error, eta * rate * rate * dt * 0.99 - 1e-4);
  // Stopping removes the viscous stress at once (it is not history).
  const Mat3 before = law.stress(s);
  law.step(s, Mat3::Zero(), dt, false);
  EXPECT_NEAR(before(0, 2) - law.stress(s)(0, 2), eta * rate, 2e-3);
  EXPECT_EQ(s.viscous.norm(), 0.0);
}

TEST(Viscosity, TangentMatchesFiniteDifferences) {
  // The full fabric law with every bin's dashpots: their tangent n eta M(R) E_k M(R)^T and the
  // rate dependence of the populations they act through.
  Parameters p = full_law();
  p.tension_clamp = false;
  p.viscosity = 0.8;
  expect_tangent_matches_finite_differences(p, "tangent (viscosity)");
}

TEST(Viscosity, RotationAboutTheVorticityAxisIsExact) {
  // The viscous stress is a function of the current D and the cohorts' current frames, so it
  // turns with a superposed rigid rotation like the springs' stress.
  Parameters p = full_law();
  p.viscosity = 0.8;
  const Law law(p);
  const double e = objectivity_error(law, spin_about(Vec3(0, 1, 0), 0.7), 0.01);
  std::printf("viscosity, rotation about the vorticity axis: max relative error %.2e\n", e);
  EXPECT_LT(e, 1e-12);
}

TEST(Formation, QuasiStaticBelowTheRateIsAConstantRatePerUnitStrain) {
  // docs/theory.md 3.4: nu = nu_0 + nu_1 gamma_q^beta gamma_dot / gamma_q below gamma_q, the
  // power law above, continuous at gamma_q (its slope jumps from nu_1 gamma_q^(beta-1) to beta
  // times that).
  Parameters p = full_law();
  p.formation_rest = 0.3;
  p.formation_coefficient = 10.0;
  p.formation_exponent = 0.8;
  p.formation_quasistatic_rate = 0.5;
  const double q = 0.5, at = p.formation_rate(q);
  EXPECT_NEAR(p.formation_rate(q * (1 - 1e-12)), at, 1e-10 * at);
  EXPECT_NEAR(at, 0.3 + 10.0 * std::pow(q, 0.8), 1e-12 * at);
  for (double g : {1e-4, 1e-2, 0.25})
    EXPECT_NEAR((p.formation_rate(g) - 0.3) / g, 10.0 * std::pow(q, 0.8) / q, 1e-12 * at / q) << g;
  EXPECT_EQ(p.formation_rate(1.0), 0.3 + 10.0);
  EXPECT_NEAR(p.formation_rate_derivative(0.1), 10.0 * std::pow(q, -0.2), 1e-12);
  EXPECT_NEAR(p.formation_rate_derivative(2.0), 8.0 * std::pow(2.0, -0.2), 1e-12);
  const double h = 1e-6;
  for (double g : {0.1, 2.0})
    EXPECT_NEAR((p.formation_rate(g + h) - p.formation_rate(g - h)) / (2 * h),
                p.formation_rate_derivative(g), 1e-6)
        << g;
  p.formation_quasistatic_rate = -1.0;
  EXPECT_THROW(p.validate(), InputError);
}

TEST(Tangent, MatchesFiniteDifferencesBelowTheQuasiStaticRate) {
  // The tangent's formation term with gamma_dot_eq (about 0.2) below gamma_q = 0.5, where
  // d nu / d gamma_dot_eq is the quasi-static nu_1 gamma_q^(beta - 1), with contact dashpots
  // (whose populations depend on it too).
  Parameters p = full_law();
  p.tension_clamp = false;
  p.formation_exponent = 0.8;
  p.formation_quasistatic_rate = 0.5;
  p.viscosity = 0.3;
  expect_tangent_matches_finite_differences(p, "tangent (quasi-static formation)");
}

TEST(ShortRates, RateDependentRatesAreExactForAnyStep) {
  // docs/theory.md 3.2: a short bin's rates r0 + r1 gamma_dot_eq are constant under a constant
  // L, so one cohort loaded by a stretching D without spin follows the closed form of
  // Relaxation.ConstantRatesWithLoadingAreExactForAnyStep at the rates of gamma_dot_eq =
  // sqrt(2 D:D + gamma_dot_min^2), to 1e-12 for any step; a slope that takes a rate below 0
  // clamps it at 0 (the population then stays constant).
  Parameters p = single_bin(0.3, 0.7, 1.5);
  p.population_rate_slope = {2.0};
  p.stress_rate_slope = {5.0};
  const Law law(p);
  const Mat3& L = stretching;
  const double gd = equivalent_shear_rate(L, p.shear_rate_min);
  const double rg = 0.3 + 2.0 * gd, rs = 0.7 + 5.0 * gd, n0 = 2.0, G = 1.5;
  EXPECT_DOUBLE_EQ(p.population_rate_at(0, gd), rg);
  EXPECT_DOUBLE_EQ(p.stress_rate_at(0, gd), rs);
  for (double dt : {1e-3, 0.1, 1.0, 10.0}) {
    State s;
    const double e = loaded_cohort_error(law, rg, rs, G, n0, dt, &s);
    std::printf("rate-dependent short rates (gd %.4f), dt %g: relative error %.2e\n", gd, dt, e);
    EXPECT_LT(e, 1e-12) << "dt " << dt;
    EXPECT_NEAR(s.cohorts[0].n / (n0 * std::exp(-rg * s.time)), 1.0, 1e-12) << "dt " << dt;
  }
  // Negative control: the rate-independent law (the same r0) is far from it.
  const Law plain(single_bin(0.3, 0.7, 1.5));
  State a = law.initial_state(), b = plain.initial_state();
  law.add_cohort(a, n0, 0.0, stressed);
  plain.add_cohort(b, n0, 0.0, stressed);
  advance(law, a, L, 0.1, 10.0, false);
  advance(plain, b, L, 0.1, 10.0, false);
  EXPECT_GT(relative(law.stress(a), plain.stress(b)), 0.1);
  // A negative slope clamps the population rate at 0 beyond r0/|r1|.
  Parameters q = p;
  q.population_rate_slope = {-10.0};
  EXPECT_EQ(q.population_rate_at(0, gd), 0.0);
  EXPECT_EQ(q.population_rate_slope_at(0, gd), 0.0);
  EXPECT_EQ(q.population_rate_slope_at(0, 0.01), -10.0);
  const Law clamped(q);
  State c = clamped.initial_state();
  clamped.add_cohort(c, n0, 0.0, stressed);
  advance(clamped, c, L, 0.5, 10.0, false);
  EXPECT_NEAR(c.cohorts[0].n, n0, 1e-14);
  // With a limit rate, a negative slope stops at it: the rate above is r0 + r1 gamma_s, its
  // slope 0; positive slopes and rates below the limit are unchanged.
  q.slope_limit_rate = 0.02;
  EXPECT_DOUBLE_EQ(q.population_rate_at(0, gd), 0.3 - 10.0 * 0.02);
  EXPECT_EQ(q.population_rate_slope_at(0, gd), 0.0);
  EXPECT_DOUBLE_EQ(q.population_rate_at(0, 0.01), 0.3 - 10.0 * 0.01);
  EXPECT_DOUBLE_EQ(q.stress_rate_at(0, gd), rs);
  const Law limited(q);
  State d = limited.initial_state();
  limited.add_cohort(d, n0, 0.0, stressed);
  advance(limited, d, L, 0.5, 10.0, false);
  EXPECT_NEAR(d.cohorts[0].n / (n0 * std::exp(-0.1 * 10.0)), 1.0, 1e-12);
  q.slope_limit_rate = -1.0;
  EXPECT_THROW(q.validate(), InputError);
}

TEST(ShortRates, TangentMatchesFiniteDifferences) {
  // The tangent's d r / d gamma_dot_eq of the short bins (r1 where the rate is positive, 0
  // where it is clamped: bin 5 at gamma_dot_eq ~ 0.2), with dashpots and collisional pressure.
  Parameters p = full_law();
  p.tension_clamp = false;
  p.population_rate_slope = {0.0, 100.0, -50.0, 20.0, 5.0, -100.0, 3.0};
  p.stress_rate_slope = {10.0, 200.0, 30.0, -40.0, 8.0, -100.0, 1.0};
  p.viscosity = 0.3;
  p.pressure_rate.assign(p.bins(), 0.02);
  expect_tangent_matches_finite_differences(p, "tangent (rate-dependent short rates)");
  p.slope_limit_rate = 0.1; // the negative slopes held above 0.1 (gamma_dot_eq ~ 0.2)
  expect_tangent_matches_finite_differences(p, "tangent (short rates, slope limit)");
  Parameters bad = p;
  bad.stress_rate_slope.pop_back();
  EXPECT_THROW(bad.validate(), InputError);
  bad = p;
  bad.population_rate_slope[1] = std::nan("");
  EXPECT_THROW(bad.validate(), InputError);
}

TEST(RateDependentStiffness, IsTheConstantLawAtTheInterpolatedScale) {
  // docs/theory.md 3.3b: under a constant L every step has the same gamma_dot_eq, so the law
  // with a slow and a fast node is, step for step, the rate-independent law whose scales are
  // g_k(gd) = (1 - w) g_slow + w g_fast, w = ln(gd/slow)/ln(fast/slow) clamped to [0, 1]. Checked
  // for the full law (fabric, dashpots, collisional pressure, newborn cohorts, merging) below,
  // between and above the nodes, and for one loaded cohort against the closed form.
  Parameters p = full_law();
  p.viscosity = 0.3;
  p.pressure_rate.assign(p.bins(), 0.02);
  p.stiffness_scale_fast.resize(p.bins());
  for (std::size_t k = 0; k < p.bins(); ++k)
    p.stiffness_scale_fast[k] = 0.5 + 0.7 * static_cast<double>(k);
  p.stiffness_rate_slow = 0.05;
  p.stiffness_rate_fast = 0.5;
  const Law law(p);
  for (double rate : {0.01, 0.2, 2.0}) {
    const Mat3 L = shear(rate);
    const double gd = equivalent_shear_rate(sym(L), p.shear_rate_min);
    const double w = p.stiffness_weight(gd);
    EXPECT_DOUBLE_EQ(w, std::clamp(std::log(gd / 0.05) / std::log(10.0), 0.0, 1.0)) << rate;
    Parameters q = p;
    q.stiffness_scale_fast.clear();
    for (std::size_t k = 0; k < p.bins(); ++k)
      q.stiffness_scale[k] = p.stiffness_scale_at(k, gd);
    const Law constant(q);
    State a = law.initial_state(), b = constant.initial_state();
    advance(law, a, L, 0.004 / rate, 10.0 / rate, false); // strain 10 in 2500 steps
    advance(constant, b, L, 0.004 / rate, 10.0 / rate, false);
    const double e = relative(law.stress(a), constant.stress(b));
    std::printf("rate-dependent stiffness at gamma_dot %g (w = %.3f): relative difference %.2e\n",
                rate, w, e);
    EXPECT_LT(e, 1e-12) << rate;
    // Negative control: the slow node's scales alone.
    if (w > 0.0) {
      Parameters slow = p;
      slow.stiffness_scale_fast.clear();
      const Law s_law(slow);
      State c = s_law.initial_state();
      advance(s_law, c, L, 0.004 / rate, 10.0 / rate, false);
      EXPECT_GT(relative(law.stress(a), s_law.stress(c)), 0.05) << rate;
    }
  }
  // One loaded cohort (isotropic, G = g(gd)) against the closed form at any step.
  Parameters one = single_bin(0.3, 0.7, 1.5);
  one.stiffness_scale_fast = {4.0};
  const double gd = equivalent_shear_rate(stretching, one.shear_rate_min);
  one.stiffness_rate_slow = 0.5 * gd;
  one.stiffness_rate_fast = 4.0 * gd;
  const double G = 1.5 + (4.0 - 1.5) * std::log(2.0) / std::log(8.0);
  EXPECT_NEAR(one.stiffness_scale_at(0, gd), G, 1e-14);
  const Law single(one);
  for (double dt : {1e-3, 0.1, 1.0, 10.0}) {
    const double e = loaded_cohort_error(single, 0.3, 0.7, G, 2.0, dt);
    EXPECT_LT(e, 1e-12) << "dt " << dt;
  }
}

TEST(RateDependentStiffness, TangentMatchesFiniteDifferences) {
  // The tangent's dG_k/d gamma_dot_eq = (dw/dgd)(G_fast - G_slow) through d gamma_dot_eq / dD,
  // with dashpots and collisional pressure: nodes around the test's gamma_dot_eq ~ 0.2 (the
  // derivative acts), and both below it (w = 1, none).
  Parameters p = loaded_tangent_law();
  p.stiffness_scale_fast.resize(p.bins());
  for (std::size_t k = 0; k < p.bins(); ++k)
    p.stiffness_scale_fast[k] = 3.0 - 0.15 * static_cast<double>(k);
  p.stiffness_rate_slow = 0.05;
  p.stiffness_rate_fast = 0.5;
  expect_tangent_matches_finite_differences(p, "tangent (rate-dependent stiffness)");
  p.stiffness_rate_slow = 0.01;
  p.stiffness_rate_fast = 0.1;
  expect_tangent_matches_finite_differences(p, "tangent (rate-dependent stiffness, above)");
  // Bad input: a size, a negative scale, nodes out of order.
  Parameters bad = p;
  bad.stiffness_scale_fast.pop_back();
  EXPECT_THROW(bad.validate(), InputError);
  bad = p;
  bad.stiffness_scale_fast[2] = -1.0;
  EXPECT_THROW(bad.validate(), InputError);
  bad = p;
  bad.stiffness_rate_fast = bad.stiffness_rate_slow;
  EXPECT_THROW(bad.validate(), InputError);
  bad = p;
  bad.stiffness_rate_slow = 0.0;
  EXPECT_THROW(bad.validate(), InputError);
}

TEST(StrainAgeStiffness, IsTheAgeLawAtTheReferenceRate) {
  // docs/theory.md 3.3c: under a constant L every contact's strain is gamma_dot_eq times its
  // age, so at gamma_dot_eq = gamma_r the stiffness age e/gamma_r is the age and the law is, step
  // for step, the age-indexed law (fabric, dashpots, collisional pressure, newborn cohorts,
  // merging). The step 0.0173/rate keeps ages off the edges (a tie would round either way). At
  // another rate it is not: negative control, > 5% at 4 gamma_r.
  Parameters p = full_law();
  p.viscosity = 0.3;
  p.pressure_rate.assign(p.bins(), 0.02);
  const Law by_age(p);
  for (double rate : {0.05, 0.4}) {
    const Mat3 L = shear(rate);
    Parameters q = p;
    q.stiffness_strain_rate = equivalent_shear_rate(sym(L), p.shear_rate_min);
    const Law by_strain(q);
    State a = by_strain.initial_state(), b = by_age.initial_state();
    advance(by_strain, a, L, 0.0173 / rate, 10.0 / rate, false);
    advance(by_age, b, L, 0.0173 / rate, 10.0 / rate, false);
    const double e = relative(by_strain.stress(a), by_age.stress(b));
    std::printf("strain-age stiffness at its reference rate %g: relative difference %.2e\n", rate,
                e);
    EXPECT_LT(e, 1e-12) << rate;
    ASSERT_EQ(a.cohorts.size(), b.cohorts.size());
    for (std::size_t i = 0; i < a.cohorts.size(); ++i)
      EXPECT_NEAR(a.cohorts[i].strain, q.stiffness_strain_rate * a.cohorts[i].age,
                  1e-12 * (1.0 + a.cohorts[i].strain));
    // Negative control: the same law sheared 4 times faster than its reference rate.
    const Mat3 fast = shear(4.0 * rate);
    State c = by_strain.initial_state(), d = by_age.initial_state();
    advance(by_strain, c, fast, 0.0173 / rate, 10.0 / rate, false);
    advance(by_age, d, fast, 0.0173 / rate, 10.0 / rate, false);
    EXPECT_GT(relative(by_strain.stress(c), by_age.stress(d)), 0.05) << rate;
  }
}

TEST(StrainAgeStiffness, OneCohortSwitchesStiffnessAtItsStrainEdge) {
  // Two bins with the same constant rates and stiffnesses G1 on [0, 1), G2 on [1, inf) of the
  // stiffness age: a cohort born at t = 0 under D reaches the edge at t* = gamma_r/gd, so with
  // q = rs - rg, S(t) = e^{-rs t} S0 + 2 n0 e^{-rs t} D [G1 (e^{q t*} - 1) + G2 (e^{q t} -
  // e^{q t*})]/q. Exact for steps whose ends fall on t*; a step across t* uses the mean stiffness
  // over the strain it passes (second order). The age law switches at t = 1 (control).
  const double rg = 0.3, rs = 0.7, G1 = 2.0, G2 = 0.5, n0 = 2.0;
  Parameters p;
  p.partition = AgePartition(std::vector<double>{1.0});
  p.long_bins = 0;
  p.population_rate = {rg, rg};
  p.stress_rate = {rs, rs};
  p.stiffness_scale = {G1, G2};
  p.fabric = {Fabric{}, Fabric{}};
  p.tension_clamp = false;
  const double gd = equivalent_shear_rate(stretching, p.shear_rate_min);
  p.stiffness_strain_rate = 0.4 * gd; // t* = 0.4
  const double ts = 0.4, qq = rs - rg;
  auto exact = [&](double t, double t_switch) {
    const double load = G1 * (std::exp(qq * std::min(t, t_switch)) - 1.0) +
                        G2 * (std::exp(qq * t) - std::exp(qq * std::min(t, t_switch)));
    return Mat3(std::exp(-rs * t) * (stressed + 2.0 * n0 * load / qq * stretching));
  };
  const Law law(p);
  for (double dt : {1e-3, 0.1, 0.4, 0.7}) {
    State s = law.initial_state();
    law.add_cohort(s, n0, 0.0, stressed);
    const double t = advance(law, s, stretching, dt, 7.0, false);
    const double e = relative(law.stress(s), exact(t, ts));
    std::printf("strain-age stiffness, one cohort, dt %g: relative error %.2e\n", dt, e);
    EXPECT_LT(e, dt == 0.7 ? 0.02 : 1e-12) << dt; // 0.7 crosses t* within the first step
    EXPECT_NEAR(s.cohorts[0].strain, gd * t, 1e-12 * gd * t);
    EXPECT_GT(relative(law.stress(s), exact(t, 1.0)), 0.05) << dt;
  }
}

TEST(StrainUnloading, IsExactForAnyStep) {
  // docs/theory.md 3.3d: a cohort at rest (D = 0) with gamma_dot_min = 0.5 still accumulates
  // strain at gamma_dot_eq = 0.5; with gamma_r = 0.25 its stiffness age is 2t and crosses the
  // edge 1 at t* = 0.5. S(t) = S0 exp(-rs t - gamma_r (U1 min(2t, 1) + U2 max(2t - 1, 0))),
  // exact for any step, also for steps across t*, since the strain integral is exact. Negative
  // control: without U.
  const double rg = 0.3, rs = 0.7, U1 = 4.0, U2 = 0.5;
  Parameters p;
  p.partition = AgePartition(std::vector<double>{1.0});
  p.long_bins = 0;
  p.population_rate = {rg, rg};
  p.stress_rate = {rs, rs};
  p.stiffness_scale = {1.0, 1.0};
  p.fabric = {Fabric{}, Fabric{}};
  p.tension_clamp = false;
  p.shear_rate_min = 0.5;
  p.stiffness_strain_rate = 0.25;
  p.unloading_per_strain = {U1, U2};
  const Law law(p);
  Parameters none = p;
  none.unloading_per_strain.clear();
  const Law plain(none);
  for (double dt : {1e-3, 0.1, 0.35, 0.7, 3.0}) {
    State s = law.initial_state(), t = plain.initial_state();
    law.add_cohort(s, 2.0, 0.0, stressed);
    plain.add_cohort(t, 2.0, 0.0, stressed);
    const double T = advance(law, s, Mat3::Zero(), dt, 6.0, false);
    advance(plain, t, Mat3::Zero(), dt, 6.0, false);
    const double lambda =
        rs * T + 0.25 * (U1 * std::min(2.0 * T, 1.0) + U2 * std::max(2.0 * T - 1.0, 0.0));
    const double e = relative(law.stress(s), std::exp(-lambda) * stressed);
    std::printf("strain unloading at rest, dt %g: relative error %.2e\n", dt, e);
    EXPECT_LT(e, 1e-12) << dt;
    EXPECT_NEAR(s.cohorts[0].n / (2.0 * std::exp(-rg * T)), 1.0, 1e-12) << dt;
    EXPECT_GT(relative(plain.stress(t), law.stress(s)), 0.5) << dt;
  }
  // Bad input: without a strain-age stiffness, a negative U, a wrong count.
  Parameters bad = p;
  bad.stiffness_strain_rate = 0.0;
  EXPECT_THROW(bad.validate(), InputError);
  bad = p;
  bad.unloading_per_strain[1] = -1.0;
  EXPECT_THROW(bad.validate(), InputError);
  bad = p;
  bad.unloading_per_strain.pop_back();
  EXPECT_THROW(bad.validate(), InputError);
}

TEST(StrainUnloading, TangentMatchesFiniteDifferences) {
  // d Lambda_S / d gamma_dot_eq gains U(s1) dt for every cohort (s1 its stiffness age at the
  // step's end) and U(ds/2) dt/2 for the newborn, with the strain-age stiffness, dashpots and
  // collisional pressure on.
  Parameters p = loaded_tangent_law();
  p.unloading_per_strain.resize(p.bins());
  for (std::size_t k = 0; k < p.bins(); ++k)
    p.unloading_per_strain[k] = 2.0 + 3.0 * double(k % 4);
  for (double reference : {0.03, 1.5}) {
    p.stiffness_strain_rate = reference;
    expect_tangent_matches_finite_differences(p, "tangent (strain unloading)");
  }
}

TEST(StrainAgeStiffness, TangentMatchesFiniteDifferences) {
  // d(mean stiffness over the strain passed)/d gamma_dot_eq for cohorts that cross a stiffness
  // edge, and the newborn's, with dashpots and collisional pressure; the reference rate below
  // and above the test's gamma_dot_eq ~ 0.2.
  Parameters p = loaded_tangent_law();
  for (std::size_t k = 0; k < p.bins(); ++k)
    p.stiffness_scale[k] = 3.0 - 0.15 * static_cast<double>(k) + 0.4 * double(k % 3);
  for (double reference : {0.03, 1.5}) {
    p.stiffness_strain_rate = reference;
    expect_tangent_matches_finite_differences(p, "tangent (strain-age stiffness)");
  }
  // Bad input: a negative or infinite reference rate, and together with a rate-dependent
  // stiffness.
  Parameters bad = p;
  bad.stiffness_strain_rate = -1.0;
  EXPECT_THROW(bad.validate(), InputError);
  bad.stiffness_strain_rate = std::numeric_limits<double>::infinity();
  EXPECT_THROW(bad.validate(), InputError);
  bad = p;
  bad.stiffness_scale_fast = bad.stiffness_scale;
  bad.stiffness_rate_slow = 0.05;
  bad.stiffness_rate_fast = 0.5;
  EXPECT_THROW(bad.validate(), InputError);
}
