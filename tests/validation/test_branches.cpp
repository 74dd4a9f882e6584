// The analysis behind the branched cases (07, 08, 10; validation/cases/branches.hpp and
// preshear.hpp) on histories with known answers: the delete-one-branch jackknife against the
// closed-form standard error and the delta method, the alignment of branch histories at the
// branch moment, the stop measures of a step, and case 08's lock-in and dashpot-net lag on a
// Kelvin-Voigt material (lag 0 once the viscous stress is removed) with a negative control (a
// Maxwell element, whose relaxation within a cycle is what the criterion must detect).
#include "validation/cases/branches.hpp"
#include "validation/cases/preshear.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

using namespace enduring;
using namespace enduring::validation;

namespace {

constexpr double pi = 3.14159265358979323846;

StressSample sample(double t, double sxz, double normal) {
  StressSample s;
  s.time = t;
  s.contact(0, 2) = s.contact(2, 0) = sxz;
  s.contact(0, 0) = s.contact(1, 1) = s.contact(2, 2) = normal;
  return s;
}

} // namespace

TEST(BranchJackknife, MeanGivesTheStandardError) {
  const std::vector<double> v{1.0, 4.0, 2.5, 7.0, 3.0, 0.5};
  const Measurement jk = branch_jackknife(int(v.size()), [&](const std::vector<bool>& use) {
    double s = 0;
    int n = 0;
    for (std::size_t i = 0; i < v.size(); ++i)
      if (use[i])
        s += v[i], ++n;
    return s / n;
  });
  const Measurement se = replica_mean(v);
  EXPECT_NEAR(jk.value, se.value, 1e-12);
  EXPECT_NEAR(jk.error, se.error, 1e-12); // exact for a linear statistic
  // A statistic that does not depend on the branches has no spread.
  EXPECT_EQ(branch_jackknife(6, [](const std::vector<bool>&) { return 3.0; }).error, 0.0);
}

TEST(BranchJackknife, RatioOfMeansMatchesTheDeltaMethod) {
  // R = sum a / sum b over n branches; delta method: var R = var(a - R b) / (n bbar^2).
  std::mt19937_64 rng(5);
  std::normal_distribution<double> na(100.0, 30.0), nb(0.0, 5.0);
  const int n = 400;
  std::vector<double> a(n), b(n);
  for (int i = 0; i < n; ++i) {
    a[std::size_t(i)] = na(rng);
    b[std::size_t(i)] = 0.8 * a[std::size_t(i)] + nb(rng); // correlated, like before/after
  }
  auto ratio = [&](const std::vector<bool>& use) {
    double sa = 0, sb = 0;
    for (int i = 0; i < n; ++i)
      if (use[std::size_t(i)])
        sa += a[std::size_t(i)], sb += b[std::size_t(i)];
    return sb / sa;
  };
  const Measurement jk = branch_jackknife(n, ratio);
  double abar = 0, r = jk.value, var = 0;
  for (int i = 0; i < n; ++i)
    abar += a[std::size_t(i)] / n;
  for (int i = 0; i < n; ++i)
    var += std::pow(b[std::size_t(i)] - r * a[std::size_t(i)], 2) / (n - 1);
  const double delta = std::sqrt(var / n) / abar;
  // Both are consistent estimators of the same error; at n = 400 they agree to a few percent.
  EXPECT_NEAR(jk.error / delta, 1.0, 0.05);
}

TEST(BranchHistory, MeanAlignsAtTheBranchMoment) {
  // Two branches whose pre-shear parts hold 3 and 2 samples before t = 0 (states written at
  // different times round to different sample phases); the mean uses the common 2.
  std::vector<std::vector<StressSample>> h(2);
  for (int i = -3; i < 4; ++i)
    h[0].push_back(sample(0.01 * i, 10.0 + i, -1.0));
  for (int i = -2; i < 5; ++i)
    h[1].push_back(sample(0.01 * i + 1e-6, 20.0 + i, -3.0));
  const auto m = mean_history(h);
  ASSERT_EQ(m.size(), 2u + 4u); // 2 before, 4 from t = 0 (the shorter after part)
  EXPECT_NEAR(m[0].time, -0.02, 1e-12);
  EXPECT_NEAR(m[0].contact(0, 2), 0.5 * (8.0 + 18.0), 1e-12);
  EXPECT_NEAR(m[2].contact(0, 2), 0.5 * (10.0 + 20.0), 1e-12);
  EXPECT_NEAR(m[5].contact(2, 2), -2.0, 1e-12);
  const auto only1 = mean_history(h, {false, true});
  EXPECT_NEAR(only1[2].contact(0, 2), 20.0, 1e-12);
}

TEST(StopMetrics, StepHistory) {
  // sigma_xz 100 -> 80 and normal stresses -300 -> -285 at the stop: drops 20% and 5%. The
  // steady window: 50 before t = -2, 100 after, so a 2-unit window sees 100 and the default
  // (the last fifth of [-10, 0] shifted, i.e. of t_stop = 10) mixes in the 50.
  std::vector<StressSample> s;
  for (int i = 0; i < 1300; ++i) {
    const double t = 0.01 * i;
    s.push_back(t < 10.0 ? sample(t, t < 8.0 ? 50.0 : 100.0, -300.0) : sample(t, 80.0, -285.0));
  }
  const StopMetrics m = stop_metrics(s, 10.0, 13.0, 2.0);
  EXPECT_NEAR(m.shear_drop, 0.2, 1e-12);
  EXPECT_NEAR(m.normal_drop, 0.05, 1e-12);
  EXPECT_NEAR(m.shear_drop_window, 0.2, 1e-12);
  EXPECT_LE(m.drop_time, 0.011);
  const StopMetrics d = stop_metrics(s, 10.0, 13.0); // window 2 = 0.2 * 10 as well
  EXPECT_NEAR(d.shear_drop_window, 0.2, 1e-12);
  const StopMetrics w = stop_metrics(s, 10.0, 13.0, 4.0); // half at 50: mean 75
  EXPECT_NEAR(w.shear_drop_window, 1.0 - 80.0 / 75.0, 1e-9);
}

namespace {

// sigma_xz of a Kelvin-Voigt material (G gamma + eta gamma_dot) on a background, plus optionally
// a Maxwell element (modulus Gm, relaxation time tau: s' = Gm gamma_dot - s / tau), under
// gamma_dot = g0 sin(w t), sampled at T/200.
std::vector<StressSample> oscillate(double T, int cycles, double G, double eta, double Gm,
                                    double tau) {
  const double g0 = 0.1, w = 2 * pi / T, dt = T / 200;
  std::vector<StressSample> out;
  double s_m = 0.0;
  for (int i = 0; i <= 200 * cycles; ++i) {
    const double t = i * dt, rate = g0 * std::sin(w * t), strain = g0 / w * (1 - std::cos(w * t));
    out.push_back(sample(t, 100.0 + G * strain + eta * rate + s_m, -300.0));
    // exact update of the Maxwell element over one step for a rate sampled at midpoint
    const double rm = g0 * std::sin(w * (t + 0.5 * dt));
    s_m = s_m * std::exp(-dt / tau) + Gm * tau * rm * (1 - std::exp(-dt / tau));
  }
  return out;
}

} // namespace

TEST(LockIn, KelvinVoigtHasNoLagNetOfTheDashpot) {
  const double G = 23000, eta = 1.6;
  const double T4 = 1e-4, T3 = 1e-3, w4 = 2 * pi / T4, w3 = 2 * pi / T3;
  const auto c4 = lock_in(oscillate(T4, 20, G, eta, 0.0, 1.0), 0.0, T4, 0.1, 20);
  const auto c3 = lock_in(oscillate(T3, 20, G, eta, 0.0, 1.0), 0.0, T3, 0.1, 20);
  const double gs = mean_of(c3, &Cycle::g_storage).value, gl = mean_of(c3, &Cycle::g_loss).value;
  EXPECT_NEAR(gs / G, 1.0, 1e-3);
  EXPECT_NEAR(gl / (eta * w3), 1.0, 1e-3);
  // The total stress lags by atan(eta w / G) = 0.41 rad at T = 1e-3 (the DEM's 0.43) ...
  EXPECT_NEAR(mean_of(c3, &Cycle::lag).value, std::atan(eta * w3 / G), 1e-3);
  // ... and by nothing once eta, measured at T = 1e-4, is taken out.
  const double eta_measured = mean_of(c4, &Cycle::g_loss).value / w4;
  EXPECT_NEAR(eta_measured, eta, 1e-3 * eta);
  EXPECT_LT(std::abs(lag_net_of_viscous(gs, gl, eta_measured, w3)), 2e-3);
}

TEST(LockIn, RelaxationWithinACycleLeavesALagNetOfTheDashpot) {
  // Negative control: a Maxwell element with tau = T / (2 pi) (omega tau = 1, the regime of
  // contacts breaking within a cycle) adds Gm/2 to G' and G'' at T = 1e-3, but nearly nothing to
  // G'' at T = 1e-4 (omega tau = 10). The lag net of the dashpot then exceeds case 08's 0.1 rad.
  const double G = 23000, eta = 1.6, Gm = 10000, T3 = 1e-3, tau = T3 / (2 * pi);
  const double T4 = 1e-4, w4 = 2 * pi / T4, w3 = 2 * pi / T3;
  const auto c4 = lock_in(oscillate(T4, 20, G, eta, Gm, tau), 0.0, T4, 0.1, 20);
  const auto c3 = lock_in(oscillate(T3, 20, G, eta, Gm, tau), 0.0, T3, 0.1, 20);
  const double eta_measured = mean_of(c4, &Cycle::g_loss).value / w4;
  const double net = lag_net_of_viscous(mean_of(c3, &Cycle::g_storage).value,
                                        mean_of(c3, &Cycle::g_loss).value, eta_measured, w3);
  // Expected: G'' net = Gm/2 - (eta_measured - eta) w3 with eta_measured - eta = Gm tau/(1+100)
  // from the element's loss at T = 1e-4; G' = G + Gm/2.
  const double extra = Gm * tau / 101.0;
  EXPECT_NEAR(net, std::atan2(Gm / 2 - extra * w3, G + Gm / 2), 5e-3);
  EXPECT_GT(net, 0.1);
}
