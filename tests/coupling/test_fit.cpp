// Tests of the calibration (coupling/fit.hpp; docs/theory.md "Calibration"): the exact steady
// state against law::Law, the NNLS, round trips from noisy synthetic data of a known law
// (coverage of the intervals, a held-out shear rate), and bad input of `enduring fit`.
#include "common/error.hpp"
#include "common/hdf5.hpp"
#include "coupling/fit.hpp"
#include "coupling/law_prm.hpp"
#include "law_fixtures.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <random>
#include <sstream>

using namespace enduring;
using namespace enduring::law;

namespace {

/// A fabric of weighted directions (more along the compression axis x - z of v_x = gd z).
Fabric weighted_fabric(double compression_weight) {
  return law::testing::fabric_of(
      {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {1, 0, -1}, {1, 0, 1}, {1, 1, -1}},
      {1.0, 1.0, 1.0, compression_weight, 0.3, 0.4});
}

/// The known law of the round trips: the standard partition (long ages from 1), binary-collision
/// rates, c_s = 1.5 and a faster long-age stress loss c_S = 1, nu = 10 gd^0.8, a
/// compression-heavy fabric growing with age, collisional pressure rates in the young bins and an
/// onset stress in the cone of the fit's onset rays. 90% of each short stress rate is unloading
/// (truth_unloading), 10% leaves through breaks (what the synthetic run files measure). Chosen so
/// that every bin's steady stress is compressive at the test rates (the tension clamp stays
/// inactive).
std::vector<double> truth_unloading() {
  return {2.7, 81.0, 126.0, 40.5, 8.1, 2.25, 0.81};
}

Parameters truth() {
  Parameters p = Parameters::example();
  p.population_rate = {2.0, 80.0, 150.0, 40.0, 8.0, 2.0, 0.8};
  p.stress_rate = {3.0, 90.0, 140.0, 45.0, 9.0, 2.5, 0.9};
  p.c_s = 1.5;
  p.c_S = 1.0;
  p.c_p = p.c_f = 0.0;
  p.stiffness = StiffnessModel::fabric;
  p.tangential_ratio = 0.2;
  p.fabric.clear();
  for (std::size_t k = 0; k < p.bins(); ++k)
    p.fabric.push_back(weighted_fabric(1.0 + 0.25 * double(k)));
  p.stiffness_scale.clear();
  for (std::size_t k = 0; k < p.bins(); ++k)
    p.stiffness_scale.push_back(0.02 * (1.0 + 0.1 * double(k)));
  p.pressure_rate.assign(p.bins(), 0.0);
  for (std::size_t k = 0; k < 5; ++k)
    p.pressure_rate[k] = 0.01 * (1.0 + 0.5 * double(k));
  p.formation_rest = 0.0;
  p.formation_coefficient = 10.0;
  p.formation_exponent = 0.8;
  const Vec3 plus = Vec3(1, 0, 1).normalized(), minus = Vec3(1, 0, -1).normalized();
  p.onset_stress =
      -(0.004 * Mat3(Vec3(1, 0, 0) * Vec3(1, 0, 0).transpose()) +
        0.003 * Mat3(Vec3(0, 1, 0) * Vec3(0, 1, 0).transpose()) +
        0.004 * Mat3(Vec3(0, 0, 1) * Vec3(0, 0, 1).transpose()) +
        0.012 * Mat3(plus * plus.transpose()) + 0.002 * Mat3(minus * minus.transpose()));
  p.validate();
  return p;
}

/// Relative precision of the data of bin k: ~1% where the contacts are, growing as
/// 1/sqrt(fraction of contacts) (counting statistics) in the sparse old bins.
double precision(const CalibrationRun& r, std::size_t k) {
  double total = 0.0;
  for (double n : r.n)
    total += n;
  return 0.01 / std::sqrt(std::max(r.n[k] / total, 1e-12)) * 0.3;
}

/// A noisy copy of the forward model: every measured quantity gets Gaussian noise of the
/// standard error the copy states (symmetric noise on S, so its symmetric part has that error).
CalibrationRun noisy(const CalibrationRun& exact, std::mt19937_64& rng) {
  std::normal_distribution<double> N(0.0, 1.0);
  CalibrationRun r = exact;
  const std::size_t K = r.n.size();
  for (std::size_t k = 0; k < K; ++k) {
    const double e = precision(exact, k);
    const double s = e * exact.S[k].norm();
    for (int i = 0; i < 3; ++i)
      for (int j = i; j < 3; ++j) {
        const double d = s * N(rng);
        r.S[k](i, j) = exact.S[k](i, j) + d;
        r.S[k](j, i) = exact.S[k](j, i) + d;
      }
    r.S_error[k] = Mat3::Constant(s);
    r.n_error[k] = e * exact.n[k];
    r.n[k] = exact.n[k] + r.n_error[k] * N(rng);
    r.hazard_error[k] = 2.0 * e * exact.hazard[k];
    r.hazard[k] = exact.hazard[k] + r.hazard_error[k] * N(rng);
    r.stress_rate_error[k] = 3.0 * e * exact.stress_rate[k];
    r.stress_rate[k] = exact.stress_rate[k] + r.stress_rate_error[k] * N(rng);
  }
  r.formation_error = 0.01 * exact.formation;
  r.formation = exact.formation + r.formation_error * N(rng);
  return r;
}

bool covers(double truth, double value, double error, double z = 1.959964) {
  return std::abs(truth - value) <= z * error;
}

} // namespace

namespace {

// Per-bin populations of the stepped steady state against the exact ones: the cuts'
// reconstruction is exact for a steady stream (measured <= 2e-4, the merging's slot phase).
constexpr double POPTOL = 1e-3;

/// law::Law of q stepped from empty in simple shear at gd (dt = 2.5e-4, t = 30), its bin totals
/// averaged over the last 4 time units (two merge slots of the widest finite bins).
AgeTotals stepped_steady_state(const Parameters& q, double gd) {
  const double dt = 2.5e-4;
  const Law law(q);
  State st = law.initial_state();
  Mat3 L = Mat3::Zero();
  L(0, 2) = gd;
  const int steps = int(30.0 / dt), average = int(4.0 / dt);
  AgeTotals mean(q.bins());
  for (int i = 0; i < steps; ++i) {
    law.step(st, L, dt, false);
    if (i >= steps - average) {
      const AgeTotals t = law.totals(st);
      for (std::size_t k = 0; k < q.bins(); ++k)
        mean.add(k, t.n[k] / average, t.S[k] / average);
    }
  }
  return mean;
}

/// law::Law of p stepped to steady state at gd against p's exact steady spectrum, with and
/// without the cuts at bin edges (docs/theory.md 3.7): every bin with >= 2% of the total within
/// 10%; with the cuts the total within 3% and every such bin's population within POPTOL,
/// without them the total within 6% (the merged cohorts age at the rates of their mean age and
/// place contacts in the wrong bin by a few percent). And the exact state of `control` more
/// than 20% away in total (the test can fail).
void expect_stepped_steady_state(const Parameters& p0, double gd, const Parameters& control,
                                 const char* what) {
  for (const bool cuts : {false, true}) {
    Parameters p = p0;
    p.cut_at_edges = cuts;
    const SteadySpectrum s = steady_spectrum(p, gd);
    const AgeTotals bins = stepped_steady_state(p, gd);
    const Mat3 total = s.total();
    for (std::size_t k = 0; k < p.bins(); ++k)
      if (s.S[k].norm() >= 0.02 * total.norm()) {
        const double rel = (bins.S[k] - s.S[k]).norm() / s.S[k].norm();
        const double rel_n = std::abs(bins.n[k] / s.n[k] - 1.0);
        std::printf("%s%s, bin %zu: law::Law vs exact %.3g, population %.2g\n", what,
                    cuts ? " (cuts)" : "", k, rel, rel_n);
        EXPECT_LT(rel, 0.10) << what << ", bin " << k << ", cuts " << cuts;
        if (cuts) {
          EXPECT_LT(rel_n, POPTOL) << what << ", bin " << k;
        }
      }
    const double e = (bins.total_S() - total).norm() / total.norm();
    const double away = (steady_spectrum(control, gd).total() - total).norm() / total.norm();
    std::printf("%s%s at gd = %g: law::Law vs the exact steady state %.3g; the control %.3g away\n",
                what, cuts ? " (cuts)" : "", gd, e, away);
    EXPECT_LT(e, cuts ? 0.03 : 0.06) << what;
    EXPECT_GT(away, 0.20) << what;
  }
}

} // namespace

TEST(Steady, CalibratedLawRunThroughLawReproducesTheFittedSpectrum) {
  // Calibrate from one noisy data set (gd = 0.5, 1, 2), then run the calibrated law itself
  // (law::Law, tension clamp on) from empty to steady state at gd = 2 (long-age time
  // c_s/gd = 0.75; t = 30 is 40 of them), bin totals averaged over the last 4 time units (two
  // merge slots of the widest finite bins).
  // Against the exact steady state of the same parameters (docs/theory.md 3.7), both ways:
  // - with the cuts at bin edges (populations by the truncated-exponential reconstruction,
  //   exact for this steady stream: every bin's population within 1e-3, measured <= 2e-4) the
  //   total stress within 1% (measured 0.27%);
  // - without them (the default) within 3% (1.4%; 2.0% before the merged cohorts' mean frame):
  //   merged cohorts age at the rates of their mean age, populations off by 1-4% per bin.
  // Every bin carrying >= 2% of the total within 10%, bin 8 ([2, 3), the first long bin) within
  // 15%: its exact steady stress has a tensile xx (+6.7e-5) that the law's tension clamp
  // forbids (measured 12.4% with the cuts; 1.9% with the clamp off).
  // Against the data it was fitted to: the same tolerance plus 1.96 of its standard error.
  const Parameters p = truth();
  std::mt19937_64 rng(7);
  std::vector<CalibrationRun> runs;
  for (double g : {0.5, 1.0, 2.0}) {
    CalibrationRun r = forward_run(p, g, truth_unloading());
    runs.push_back(noisy(r, rng));
  }
  const Calibration c = calibrate(runs);
  const Parameters& q = c.parameters;
  const double gd = 2.0;
  const SteadySpectrum s = steady_spectrum(q, gd);
  const Mat3 total = s.total();
  for (const bool cuts : {false, true}) {
    Parameters qc = q;
    qc.cut_at_edges = cuts;
    const AgeTotals mean = stepped_steady_state(qc, gd);
    const double total_error = (mean.total_S() - total).norm() / total.norm();
    Mat3 data = Mat3::Zero(), var = Mat3::Zero();
    for (std::size_t k = 0; k < q.bins(); ++k) {
      data += runs[2].S[k];
      var += runs[2].S_error[k].cwiseProduct(runs[2].S_error[k]);
    }
    const double data_error = (sym(mean.total_S()) - sym(data)).norm() / data.norm();
    std::printf("calibrated law::Law%s at gd = 2: total stress %.3g relative to its exact steady "
                "state, %.3g relative to the fitted data (data error %.3g)\n",
                cuts ? " (cuts)" : "", total_error, data_error, std::sqrt(var.sum()) / data.norm());
    const double tol = cuts ? 0.01 : 0.03;
    EXPECT_LT(total_error, tol) << "cuts " << cuts;
    EXPECT_LT(data_error, tol + 1.96 * std::sqrt(var.sum()) / data.norm()) << "cuts " << cuts;
    for (std::size_t k = 0; k < q.bins(); ++k) {
      const double rel = (mean.S[k] - s.S[k]).norm() / s.S[k].norm();
      if (s.S[k].norm() >= 0.02 * total.norm()) {
        const double rel_n = std::abs(mean.n[k] / s.n[k] - 1.0);
        std::printf("calibrated%s, bin %zu: law::Law vs exact %.3g, population %.2g\n",
                    cuts ? " (cuts)" : "", k, rel, rel_n);
        EXPECT_LT(rel, k == 8 ? 0.15 : 0.10) << "bin " << k << ", cuts " << cuts;
        if (cuts) {
          EXPECT_LT(rel_n, POPTOL) << "bin " << k;
        }
      }
    }
  }
  // The normal stress difference is not zero: the cohorts turn with the material (Jaumann).
  EXPECT_GT(std::abs(total(0, 0) - total(2, 2)), 0.01 * std::abs(total(0, 2)));
}

TEST(Steady, OneIsotropicCohortGivesTheJaumannMaxwellClosedForm) {
  // One bin of everything: no formation of new stress beyond loading; the spectrum of
  // sigma' = 2 g n D - sigma/tau with rotation is the steady Jaumann-Maxwell stress of
  // docs/theory.md Sec. 6 per contact density: sigma_xz = g n c_s/(1 + c_s^2)... with the
  // population n = nu tau and stress decaying at the same rate, the steady stress is
  // int_0^inf 2 g nu e^{-a/tau} (loading age a) rotated: closed form via z = c + i u.
  Parameters p = truth();
  p.partition = AgePartition({1.0});
  p.long_bins = 1;
  p.population_rate = {0.0};
  p.stress_rate = {0.0};
  p.stiffness = StiffnessModel::isotropic;
  p.stiffness_scale = {0.5, 0.5};
  p.fabric.assign(2, Fabric{});
  p.onset_stress.setZero();
  p.c_s = 2.0;
  p.c_S = 0.0; // one rate for population and stress, no collisional pressure
  p.pressure_rate.clear();
  const double gd = 1.0, nu = p.formation_rate(gd);
  const SteadySpectrum s = steady_spectrum(p, gd);
  // For ages a in [1, inf) only: S = int_1^inf p(a) * (stress per contact) ... computed here by
  // direct quadrature of the cohort ODE in complex form: dz/da = n(a) g + (i - 1/c_s... ) is not
  // separable with n(a) piecewise, so check the total against numerical quadrature instead.
  // Cohort (per unit density born at a=0): population e^{-r(a)} with r = 0 below 1, gd/c_s above;
  // stress density z(a) = c + i u with dz/da = 2 g n(a) (D_xz = gd/2 -> c' = g gd n(a)) and
  // rotation: dz/da = g gd p(a) + (i gd - r(a)) z... integrate with RK4, fine steps.
  const double g = 0.5, rl = gd / p.c_s;
  auto rate = [&](double a) { return a < 1.0 ? 0.0 : rl; };
  std::complex<double> zz = 0.0, integral = 0.0;
  double pop = nu, a = 0.0;
  const double h = 1e-4;
  auto f = [&](double age, std::complex<double> zv, double popv) {
    return std::complex<double>(g * gd * popv, 0.0) +
           std::complex<double>(-rate(age), gd) * zv; // u' = c gd - r u with u = N1/2
  };
  while (a < 60.0) {
    // population is exact: e^{-r (a - 1)} beyond 1
    auto P = [&](double x) { return x < 1.0 ? nu : nu * std::exp(-rl * (x - 1.0)); };
    const double h2 = (a < 1.0 && a + h > 1.0) ? 1.0 - a : h;
    const auto k1 = f(a, zz, P(a));
    const auto k2 = f(a + 0.5 * h2, zz + 0.5 * h2 * k1, P(a + 0.5 * h2));
    const auto k3 = f(a + 0.5 * h2, zz + 0.5 * h2 * k2, P(a + 0.5 * h2));
    const auto k4 = f(a + h2, zz + h2 * k3, P(a + h2));
    const auto zn = zz + h2 / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
    integral += 0.5 * h2 * (zz + zn);
    zz = zn;
    a += h2;
    pop = P(a);
  }
  (void)pop;
  const Mat3 total = s.total();
  // Trapezoid in age: error ~ h^2 |z''| ~ 1e-8 relative.
  EXPECT_NEAR(total(0, 2), integral.real(), 1e-6 * std::abs(integral));
  EXPECT_NEAR(0.5 * (total(0, 0) - total(2, 2)), integral.imag(), 1e-6 * std::abs(integral));
}

TEST(Nnls, SolvesAKnownBoundConstrainedProblem) {
  // min ||A x - b|| with x >= 0 where the unconstrained optimum has x_1 < 0: the solution puts
  // x_1 = 0 and solves the rest; the KKT conditions hold (gradient <= 0 where x = 0).
  Eigen::MatrixXd A(4, 3);
  A << 1, 0, 1, 0, 1, 1, 1, 1, 0, 1, 2, 1;
  const Eigen::VectorXd x_true = (Eigen::VectorXd(3) << 0.5, -0.7, 1.2).finished();
  const Eigen::VectorXd b = A * x_true + Eigen::VectorXd::Constant(4, 0.01);
  const Eigen::VectorXd x = nnls(A, b);
  ASSERT_TRUE((x.array() >= 0.0).all());
  const Eigen::VectorXd w = A.transpose() * (b - A * x);
  for (int j = 0; j < 3; ++j) {
    if (x(j) > 0.0)
      EXPECT_NEAR(w(j), 0.0, 1e-12);
    else
      EXPECT_LE(w(j), 1e-12);
  }
  EXPECT_EQ(x(1), 0.0);
  // An interior optimum is the ordinary least-squares solution.
  const Eigen::VectorXd y = (Eigen::VectorXd(3) << 0.3, 0.2, 0.9).finished();
  EXPECT_LT((nnls(A, A * y) - y).norm(), 1e-12);
}

TEST(Nnls, WithLinearInequalitiesMatchesTheBestFeasibleActiveSet) {
  // min ||A x - b|| with x >= 0 and G x >= 0 (homogeneous, as the flow-curve constraints of the
  // calibration are): against brute force over every set of constraints held as equalities (the
  // optimum of a convex problem is the best feasible one of these). Random problems, a fixed
  // seed; every fourth with a repeated column (rank-deficient A, regularized by 1e-7).
  std::mt19937 rng(7);
  std::normal_distribution<double> N01;
  int constrained = 0;
  for (int trial = 0; trial < 40; ++trial) {
    const long m = 10, n = 5, g = 4;
    Eigen::MatrixXd A(m, n), G(g, n);
    Eigen::VectorXd b(m);
    for (long i = 0; i < m; ++i) {
      b(i) = 2.0 * N01(rng);
      for (long j = 0; j < n; ++j)
        A(i, j) = N01(rng);
    }
    if (trial % 4 == 3)
      A.col(4) = A.col(1);
    for (long i = 0; i < g; ++i) // x_{i+1} >= (1 + c) x_i, c random: a "rising" curve
      G.row(i) = Eigen::RowVectorXd::Zero(n);
    for (long i = 0; i < g; ++i) {
      G(i, i + 1) = 1.0;
      G(i, i) = -(1.0 + 0.3 * std::abs(N01(rng)));
    }
    Eigen::MatrixXd C(n + g, n);
    C << Eigen::MatrixXd::Identity(n, n), G;
    double best = std::numeric_limits<double>::infinity();
    for (unsigned mask = 0; mask < (1u << (n + g)); ++mask) {
      std::vector<long> rows;
      for (long i = 0; i < n + g; ++i)
        if (mask & (1u << i))
          rows.push_back(i);
      Eigen::MatrixXd Ceq(long(rows.size()), n);
      for (std::size_t i = 0; i < rows.size(); ++i)
        Ceq.row(long(i)) = C.row(rows[i]);
      Eigen::MatrixXd Z = Eigen::MatrixXd::Identity(n, n);
      if (!rows.empty()) {
        const Eigen::JacobiSVD<Eigen::MatrixXd> svd(Ceq, Eigen::ComputeFullV);
        const long rank = svd.rank();
        Z = svd.matrixV().rightCols(n - rank);
      }
      Eigen::VectorXd x = Eigen::VectorXd::Zero(n);
      if (Z.cols() > 0)
        x = Z * (A * Z).completeOrthogonalDecomposition().solve(b);
      if (((C * x).array() >= -1e-10).all())
        best = std::min(best, (A * x - b).squaredNorm());
    }
    const ConstrainedSolution s = nnls_constrained(A, b, G);
    const Eigen::VectorXd& x = s.x;
    ASSERT_TRUE((x.array() >= 0.0).all());
    EXPECT_TRUE(((G * x).array() >= -1e-9 * (1.0 + x.norm())).all()) << "trial " << trial;
    // The regularization moves the optimum by ~1e-14 relative; round-off through R^-1 more.
    EXPECT_NEAR((A * x - b).squaredNorm(), best, 1e-8 * (1.0 + best)) << "trial " << trial;
    const Eigen::VectorXd plain = nnls(A, b);
    if (((G * plain).array() >= 0.0).all()) { // then it is the NNLS solution itself
      EXPECT_EQ((x - plain).norm(), 0.0);
    } else
      ++constrained;
  }
  // The test means something only if NNLS alone violates the inequalities in many trials.
  EXPECT_GE(constrained, 10);
}

namespace {

/// Exact data of a law at gd = 0.5, 1, 2 with the errors of the noisy copies (the round trips').
std::vector<CalibrationRun> exact_runs(const Parameters& p) {
  std::vector<CalibrationRun> runs;
  for (double gd : {0.5, 1.0, 2.0}) {
    CalibrationRun r = forward_run(p, gd, truth_unloading());
    std::mt19937_64 rng(1);
    const CalibrationRun e = noisy(r, rng);
    r.S_error = e.S_error;
    r.n_error = e.n_error;
    r.hazard_error = e.hazard_error;
    r.stress_rate_error = e.stress_rate_error;
    r.formation_error = e.formation_error;
    runs.push_back(r);
  }
  return runs;
}

} // namespace

TEST(Calibration, NoiseFreeDataGiveBackTheLaw) {
  // Three shear rates, exact data with stated errors: every fitted parameter equals the truth
  // to 1e-6 relative (the forward model and the fit use the same exact steady state; the rest
  // is round-off in the least squares).
  const Parameters p = truth();
  const Calibration c = calibrate(exact_runs(p));
  const Parameters& q = c.parameters;
  std::printf("noise-free: %zu Levenberg-Marquardt iterations, spectrum chi2 %.3g\n", c.iterations,
              c.residuals[4].chi2);
  EXPECT_EQ(q.long_bins, p.long_bins);
  EXPECT_NEAR(q.c_s, p.c_s, 1e-9 * p.c_s);
  // The closure's fitted rates: unloading u_k (the stress loss the breaks do not carry), the
  // long-age stress Weissenberg number c_S and the collisional pressure rates q_k.
  EXPECT_NEAR(q.c_S, p.c_S, 1e-6 * p.c_S);
  for (std::size_t k = 0; k < p.short_bins(); ++k)
    EXPECT_NEAR(c.unloading_rate[k], truth_unloading()[k], 1e-6 * truth_unloading()[k])
        << "bin " << k;
  // q_k to 1e-5 of q_0: the least constrained of the fitted parameters (a bin's q_k and its
  // u_k, u1_k trade against each other; the fit stops at chi2 ~ 1e-15, where they still move by
  // ~1e-6 relative).
  ASSERT_EQ(q.pressure_rate.size(), p.bins());
  for (std::size_t k = 0; k < p.bins(); ++k)
    EXPECT_NEAR(q.pressure_rate[k], p.pressure_rate[k], 1e-5 * p.pressure_rate[0]) << "bin " << k;
  EXPECT_NEAR(q.formation_coefficient, p.formation_coefficient, 1e-9 * p.formation_coefficient);
  EXPECT_NEAR(q.formation_exponent, p.formation_exponent, 1e-9);
  for (std::size_t k = 0; k < p.short_bins(); ++k) {
    EXPECT_NEAR(q.population_rate[k], p.population_rate[k], 1e-9 * p.population_rate[k]);
    EXPECT_NEAR(q.stress_rate[k], p.stress_rate[k], 1e-6 * p.stress_rate[k]); // b_k + u_k
  }
  for (std::size_t k = 0; k < p.bins(); ++k)
    EXPECT_NEAR(q.stiffness_scale[k], p.stiffness_scale[k], 1e-6 * p.stiffness_scale[k])
        << "bin " << k;
  EXPECT_LT((q.onset_stress - p.onset_stress).norm(), 1e-6 * p.onset_stress.norm());
  for (std::size_t k = 0; k < p.bins(); ++k)
    EXPECT_LT((q.fabric[k].nn - p.fabric[k].nn).norm(), 1e-9) << "bin " << k;
  // law.prm with the uncertainties as comments reads back to the same law.
  params::Registry r;
  declare(r);
  r.parse_string(calibrated_prm(c));
  const Parameters back = read(r);
  EXPECT_NEAR(back.c_s, q.c_s, 1e-12 * q.c_s);
  EXPECT_EQ(back.stiffness_scale.size(), q.stiffness_scale.size());
  EXPECT_NE(calibrated_prm(c).find("# standard error"), std::string::npos);
  EXPECT_EQ(back.c_S, q.c_S);
  EXPECT_EQ(back.pressure_rate.size(), q.pressure_rate.size());
}

TEST(Calibration, RateDependentShortRatesAreFittedBack) {
  // docs/theory.md 3.2, 10.1: a law whose short-age rates grow with the shear rate, r0 + r1
  // gamma_dot_eq (here 20-40% faster at gd = 2 than at 0.5), gives exact data at three rates; the
  // fit (slopes on, the default) gives r0, r1 of the population and break rates back to 1e-9 and
  // the rest to 1e-6, with the spectrum fitted to round-off. Negative control: the same data with
  // --short-rates constant leave the short-rate residuals far above their errors (chi2/dof > 10)
  // and the spectrum too (> 1).
  Parameters p = truth();
  p.population_rate_slope = {0.5, 10.0, 30.0, 8.0, 2.0, 0.3, 0.1};
  p.stress_rate_slope = {0.6, 12.0, 25.0, 9.0, 2.5, 0.4, 0.12};
  const std::vector<CalibrationRun> runs = exact_runs(p);
  const Calibration c = calibrate(runs);
  const Parameters& q = c.parameters;
  ASSERT_TRUE(c.short_rate_slopes);
  ASSERT_EQ(q.population_rate_slope.size(), p.short_bins());
  for (std::size_t k = 0; k < p.short_bins(); ++k) {
    EXPECT_NEAR(q.population_rate[k], p.population_rate[k], 1e-9 * p.population_rate[k]) << k;
    EXPECT_NEAR(q.population_rate_slope[k], p.population_rate_slope[k],
                1e-9 * p.population_rate_slope[k])
        << k;
    EXPECT_NEAR(q.stress_rate[k], p.stress_rate[k], 1e-6 * p.stress_rate[k]) << k; // b + u
    EXPECT_NEAR(q.stress_rate_slope[k], p.stress_rate_slope[k], 1e-9 * p.stress_rate_slope[k]) << k;
    EXPECT_NEAR(c.unloading_rate[k], truth_unloading()[k], 1e-6 * truth_unloading()[k]) << k;
    EXPECT_GT(c.population_rate_slope_error[k], 0.0) << k;
  }
  for (std::size_t k = 0; k < p.bins(); ++k)
    EXPECT_NEAR(q.stiffness_scale[k], p.stiffness_scale[k], 1e-6 * p.stiffness_scale[k]) << k;
  EXPECT_NEAR(q.c_S, p.c_S, 1e-6 * p.c_S);
  EXPECT_LT(c.residuals[4].per_dof(), 1e-10);
  EXPECT_NE(c.report.find("short-age rates r0 + r1 gamma_dot_eq"), std::string::npos);
  EXPECT_NE(calibrated_prm(c).find("set Population rate slopes"), std::string::npos);
  CalibrationOptions constant;
  constant.short_rate_slopes = false;
  const Calibration plain = calibrate(runs, constant);
  EXPECT_FALSE(plain.short_rate_slopes);
  EXPECT_TRUE(plain.parameters.population_rate_slope.empty());
  std::printf("rate-dependent short rates: chi2/dof of the population rates %.3g (slopes) vs "
              "%.3g (constant), of the spectrum %.3g vs %.3g\n",
              c.residuals[0].per_dof(), plain.residuals[0].per_dof(), c.residuals[4].per_dof(),
              plain.residuals[4].per_dof());
  EXPECT_EQ(plain.residuals[0].quantity.find("rate-independent") != std::string::npos, true);
  EXPECT_LT(c.residuals[0].chi2, 1e-12);
  EXPECT_GT(plain.residuals[0].per_dof(), 10.0);
  EXPECT_GT(plain.residuals[4].per_dof(), 1.0);
  // The slope limit: off by default; --slope-limit fastest sets it to the fastest run (2).
  EXPECT_EQ(q.slope_limit_rate, 0.0);
  CalibrationOptions limited;
  limited.slope_limit_at_fastest = true;
  EXPECT_EQ(calibrate(runs, limited).parameters.slope_limit_rate, 2.0);
  // One shear rate: no slopes, and the report says why.
  const Calibration one = calibrate({runs[1]});
  EXPECT_FALSE(one.short_rate_slopes);
  bool noted = false;
  for (const std::string& n : one.notes)
    noted = noted || n.find("no slopes fitted") != std::string::npos;
  EXPECT_TRUE(noted);
}

TEST(Calibration, RateDependentStiffnessIsFittedBack) {
  // docs/theory.md 3.3b, 10.1: a law whose stiffness scales at gd = 2 are 0.6-1.8 times those at
  // gd = 0.5 (linear in ln gd between: the nodes are the slowest and fastest runs' gamma_dot_eq)
  // gives exact data at 0.5, 1, 2; --stiffness-rates interpolated gives both nodes' scales back
  // to 1e-6 with the spectrum fitted to round-off. Negative control: --stiffness-rates constant
  // (the default) leaves the spectrum far above its errors (chi2/dof > 10) once they are 100
  // times smaller than the fixture's (at the fixture's, the unloading slopes absorb most of it:
  // chi2/dof 0.85).
  Parameters p = truth();
  p.stiffness_scale_fast.resize(p.bins());
  for (std::size_t k = 0; k < p.bins(); ++k)
    p.stiffness_scale_fast[k] = p.stiffness_scale[k] * (0.6 + 0.08 * static_cast<double>(k));
  p.stiffness_rate_slow = std::hypot(0.5, p.shear_rate_min);
  p.stiffness_rate_fast = std::hypot(2.0, p.shear_rate_min);
  const std::vector<CalibrationRun> runs = exact_runs(p);
  CalibrationOptions interpolated;
  interpolated.rate_dependent_stiffness = true;
  const Calibration c = calibrate(runs, interpolated);
  const Parameters& q = c.parameters;
  ASSERT_TRUE(c.rate_dependent_stiffness);
  ASSERT_TRUE(q.rate_dependent_stiffness());
  EXPECT_EQ(q.stiffness_rate_slow, p.stiffness_rate_slow);
  EXPECT_EQ(q.stiffness_rate_fast, p.stiffness_rate_fast);
  for (std::size_t k = 0; k < p.bins(); ++k) {
    EXPECT_NEAR(q.stiffness_scale[k], p.stiffness_scale[k], 1e-6 * p.stiffness_scale[k]) << k;
    EXPECT_NEAR(q.stiffness_scale_fast[k], p.stiffness_scale_fast[k],
                1e-6 * p.stiffness_scale_fast[k])
        << k;
    EXPECT_GT(c.stiffness_scale_fast_error[k], 0.0) << k;
  }
  EXPECT_LT(c.residuals[4].per_dof(), 1e-10);
  EXPECT_NE(c.report.find("g_k at the slowest -> fastest run"), std::string::npos);
  {
    const std::string file = ::testing::TempDir() + "rate_dependent_stiffness.prm";
    std::ofstream(file) << calibrated_prm(c);
    EXPECT_TRUE(read_file(file) == q);
  }
  // At these errors (0.3-3%) the constant law absorbs much of it in its unloading slopes (its
  // chi2/dof is ~0.9); with the spectrum 100 times more precise it cannot.
  std::vector<CalibrationRun> precise = runs;
  for (CalibrationRun& r : precise)
    for (Mat3& e : r.S_error)
      e *= 0.01;
  CalibrationOptions constant;
  constant.rate_dependent_stiffness = false;
  const Calibration plain = calibrate(precise, constant);
  EXPECT_LT(calibrate(precise, interpolated).residuals[4].per_dof(), 1e-8);
  EXPECT_FALSE(plain.parameters.rate_dependent_stiffness());
  std::printf("rate-dependent stiffness: spectrum chi2/dof %.3g (interpolated) vs %.3g "
              "(constant)\n",
              c.residuals[4].per_dof(), plain.residuals[4].per_dof());
  EXPECT_GT(plain.residuals[4].per_dof(), 10.0);
  // One shear rate: nothing to interpolate.
  EXPECT_FALSE(calibrate({runs[1]}, interpolated).rate_dependent_stiffness);
  // The default is the rate-independent stiffness (docs/theory.md 3.3b: on the quick tier the
  // interpolation deepens the flow curve's dip).
  EXPECT_FALSE(calibrate(runs).rate_dependent_stiffness);
}

namespace {

/// truth() with the stiffness maps indexed by the strain since formation (docs/theory.md 3.3c),
/// reference rate 1, and scales that grow by 1.6 from bin to bin (so that the index matters).
Parameters strain_truth() {
  Parameters p = truth();
  for (std::size_t k = 0; k < p.bins(); ++k)
    p.stiffness_scale[k] = 0.004 * std::pow(1.6, double(k));
  p.stiffness_strain_rate = 1.0;
  p.validate();
  return p;
}

} // namespace

TEST(Steady, StrainAgeStiffnessIsTheIntegratedLawsSteadyState) {
  // docs/theory.md 3.3c, 10.2: the steady spectrum of a strain-age stiffness integrates over the
  // age bins cut at the stiffness edges gamma_r e_j / gamma_dot_eq. At gamma_dot_eq = gamma_r
  // nothing is cut: the age law's spectrum to round-off. At gd = 2 gamma_r (the edges at half
  // the ages) against law::Law itself, stepped to steady state as in
  // CalibratedLawRunThroughLawReproducesTheFittedSpectrum, tension clamp off (the exact state
  // has none; with it the long bins, turned by W a ~ 3 rad, lose 40-90% of their stress to it):
  // the total within 3% (1.2% measured, 3.2% before the cuts and the mean frame of 3.7; the
  // stiffness switches by strain are not cut, so part of it is the merged cohorts' switching at
  // once), every bin with >= 2% of the total within 10% (5.1% measured, 6.5% before). Negative
  // control: the age-indexed law's exact state at gd = 2 is
  // > 20% away (24.5%; 40-64% in bins 7-10).
  Parameters p = strain_truth();
  p.tension_clamp = false;
  Parameters by_age = p;
  by_age.stiffness_strain_rate = 0.0;
  const double gr = std::hypot(1.0, p.shear_rate_min);
  Parameters at_ref = p;
  at_ref.stiffness_strain_rate = gr;
  const Mat3 same = steady_spectrum(at_ref, 1.0).total(),
             age = steady_spectrum(by_age, 1.0).total();
  EXPECT_LT((same - age).norm(), 1e-12 * age.norm());
  expect_stepped_steady_state(p, 2.0, by_age, "strain-age stiffness");
}

TEST(Calibration, StrainAgeStiffnessIsFittedBack) {
  // docs/theory.md 3.3c, 10.1: exact data of strain_truth() at 0.5, 1, 2; --stiffness-age at the
  // truth's reference rate gives every stiffness scale back to 1e-6 with the spectrum fitted to
  // round-off, and writes the reference rate to law.prm. Negative control: the age-indexed
  // stiffness (the default) on the same data with 100 times smaller errors, chi2/dof > 10.
  const Parameters p = strain_truth();
  const std::vector<CalibrationRun> runs = exact_runs(p);
  CalibrationOptions strain;
  strain.stiffness_strain_rate = p.stiffness_strain_rate;
  const Calibration c = calibrate(runs, strain);
  const Parameters& q = c.parameters;
  EXPECT_EQ(q.stiffness_strain_rate, p.stiffness_strain_rate);
  for (std::size_t k = 0; k < p.bins(); ++k)
    EXPECT_NEAR(q.stiffness_scale[k], p.stiffness_scale[k], 1e-6 * p.stiffness_scale[k]) << k;
  EXPECT_LT(c.residuals[4].per_dof(), 1e-10);
  {
    const std::string file = ::testing::TempDir() + "strain_age_stiffness.prm";
    std::ofstream(file) << calibrated_prm(c);
    EXPECT_TRUE(read_file(file) == q);
  }
  // The default reference rate: the geometric mean of the runs' gamma_dot_eq.
  CalibrationOptions automatic;
  automatic.stiffness_strain_rate = -1.0;
  const double mean =
      std::cbrt(std::hypot(0.5, p.shear_rate_min) * std::hypot(1.0, p.shear_rate_min) *
                std::hypot(2.0, p.shear_rate_min));
  EXPECT_NEAR(calibrate(runs, automatic).parameters.stiffness_strain_rate, mean, 1e-12 * mean);
  std::vector<CalibrationRun> precise = runs;
  for (CalibrationRun& r : precise)
    for (Mat3& e : r.S_error)
      e *= 0.01;
  const Calibration plain = calibrate(precise);
  std::printf("strain-age stiffness: spectrum chi2/dof %.3g (strain) vs %.3g (age, errors/100)\n",
              c.residuals[4].per_dof(), plain.residuals[4].per_dof());
  EXPECT_EQ(plain.parameters.stiffness_strain_rate, 0.0);
  EXPECT_GT(plain.residuals[4].per_dof(), 10.0);
  // Not together with the rate-dependent stiffness.
  strain.rate_dependent_stiffness = true;
  EXPECT_THROW(calibrate(runs, strain), InputError);
}

namespace {

/// strain_truth() with an unloading per unit strain (docs/theory.md 3.3d) in the network bins
/// 4-6 and, as `enduring fit` writes it, the last short bin's U_6 in the long bins.
Parameters strain_unloading_truth() {
  Parameters p = strain_truth();
  p.unloading_per_strain.assign(p.bins(), 1.5);
  for (std::size_t j = 0; j < 4; ++j)
    p.unloading_per_strain[j] = 0.0;
  p.unloading_per_strain[4] = 1.0;
  p.unloading_per_strain[5] = 2.0;
  p.validate();
  return p;
}

} // namespace

TEST(Steady, StrainUnloadingIsTheIntegratedLawsSteadyState) {
  // docs/theory.md 3.3d, 10.2: a piece of the refined age bins loses stress at its age bin's rate
  // plus U_j gamma_dot_eq of its stiffness bin j. At gamma_dot_eq = gamma_r the stiffness bins
  // are the age bins: the age law with r_S,k + U_k gamma_r and 1/c_S + U_long, to round-off.
  // At gd = 2 gamma_r against law::Law stepped to steady state (clamp off, as in
  // StrainAgeStiffnessIsTheIntegratedLawsSteadyState, whose 6% and 10% it keeps). Negative
  // control: the exact state without U is > 20% away.
  Parameters p = strain_unloading_truth();
  p.tension_clamp = false;
  const double gr = std::hypot(1.0, p.shear_rate_min);
  {
    Parameters at_ref = p;
    at_ref.stiffness_strain_rate = gr;
    Parameters by_age = at_ref;
    by_age.stiffness_strain_rate = 0.0;
    by_age.unloading_per_strain.clear();
    for (std::size_t k = 0; k < p.short_bins(); ++k)
      by_age.stress_rate[k] += p.unloading_per_strain[k] * gr;
    by_age.c_S = 1.0 / (1.0 / p.c_S + p.unloading_per_strain.back());
    const Mat3 same = steady_spectrum(at_ref, 1.0).total(),
               age = steady_spectrum(by_age, 1.0).total();
    EXPECT_LT((same - age).norm(), 1e-12 * age.norm());
  }
  Parameters none = p;
  none.unloading_per_strain.clear();
  expect_stepped_steady_state(p, 2.0, none, "strain unloading (control: without U)");
}

TEST(Calibration, StrainUnloadingIsFittedBack) {
  // docs/theory.md 3.3d, 10.1: exact data of strain_unloading_truth() at 0.5, 1, 2 with
  // --stiffness-age at its reference rate and --unloading-age strain: U_j of the short stiffness
  // bins, the time unloading u_k, c_S and the stiffness scales come back to 1e-6 (U_j = 0 to
  // 1e-6 absolute) with the spectrum fitted to round-off; law.prm reads back. Negative control:
  // the unloading slopes per age bin (--unloading-age time) on the same data with 100 times
  // smaller errors, chi2/dof > 10. Refused: without a strain-age stiffness, and with
  // --unloading none.
  const Parameters p = strain_unloading_truth();
  const std::vector<CalibrationRun> runs = exact_runs(p);
  CalibrationOptions strain;
  strain.stiffness_strain_rate = p.stiffness_strain_rate;
  strain.strain_unloading = true;
  const Calibration c = calibrate(runs, strain);
  const Parameters& q = c.parameters;
  std::printf("strain unloading: %zu iterations, spectrum chi2/dof %.3g\n", c.iterations,
              c.residuals[4].per_dof());
  EXPECT_LT(c.residuals[4].per_dof(), 1e-10);
  ASSERT_EQ(q.unloading_per_strain.size(), p.bins());
  ASSERT_EQ(c.unloading_per_strain.size(), p.short_bins());
  for (std::size_t j = 0; j < p.bins(); ++j) {
    const double u = p.unloading_per_strain[j];
    EXPECT_NEAR(q.unloading_per_strain[j], u, 1e-6 * std::max(u, 1.0)) << "bin " << j;
  }
  for (std::size_t j = 0; j < p.short_bins(); ++j) {
    EXPECT_EQ(c.unloading_per_strain[j], q.unloading_per_strain[j]);
    std::printf("bin %zu: U %.8g (truth %.3g) +- %.3g, u %.8g (truth %.3g)\n", j,
                c.unloading_per_strain[j], p.unloading_per_strain[j],
                c.unloading_per_strain_error[j], c.unloading_rate[j], truth_unloading()[j]);
    EXPECT_NEAR(c.unloading_rate[j], truth_unloading()[j], 1e-6 * truth_unloading()[j]) << j;
    EXPECT_EQ(q.stress_rate_slope[j], c.break_stress_rate_slope[j]); // breaks only
  }
  for (std::size_t k = 0; k < p.bins(); ++k)
    EXPECT_NEAR(q.stiffness_scale[k], p.stiffness_scale[k], 1e-6 * p.stiffness_scale[k]) << k;
  EXPECT_NEAR(q.c_S, p.c_S, 1e-6 * p.c_S);
  EXPECT_NE(c.report.find("unloading per unit strain U_j"), std::string::npos);
  {
    const std::string file = ::testing::TempDir() + "strain_unloading.prm";
    std::ofstream(file) << calibrated_prm(c);
    EXPECT_TRUE(read_file(file) == q);
  }
  std::vector<CalibrationRun> precise = runs;
  for (CalibrationRun& r : precise)
    for (Mat3& e : r.S_error)
      e *= 0.01;
  CalibrationOptions slopes = strain;
  slopes.strain_unloading = false;
  const Calibration time = calibrate(precise, slopes);
  std::printf("strain unloading: spectrum chi2/dof %.3g (per strain) vs %.3g (slopes per age "
              "bin, errors/100)\n",
              c.residuals[4].per_dof(), time.residuals[4].per_dof());
  EXPECT_TRUE(time.parameters.unloading_per_strain.empty());
  EXPECT_GT(time.residuals[4].per_dof(), 10.0);
  CalibrationOptions no_strain_age = strain;
  no_strain_age.stiffness_strain_rate = 0.0;
  EXPECT_THROW(calibrate(runs, no_strain_age), InputError);
  CalibrationOptions no_unloading = strain;
  no_unloading.fit_unloading = false;
  EXPECT_THROW(calibrate(runs, no_unloading), InputError);
}

TEST(Calibration, RunToRunScatterFromReplicatesWeightsEachRunsLevel) {
  // docs/theory.md 10.9: two replicate runs per rate whose whole spectra are 8% above and below
  // the truth (a run-level fluctuation the runs' own errors, 0.3-3% per bin, do not contain).
  // replicate_scatter measures it: per quantity sum (x - mean)^2/mean^2 over one degree of
  // freedom per pair = 2 (0.08)^2, less the runs' relative jackknife variance, so s ~ 0.113.
  // --run-scatter replicates then treats each run's level as uncertain by s: it recovers the
  // truth's steady sigma_xz and pressure at every rate to 1% (the pairs' mean is the truth) with a
  // spectrum chi2/dof < 1.5 (0.007: the shapes are exact). Negative control: --run-scatter
  // none (the default), chi2/dof > 5 (7.7).
  const Parameters p = truth();
  std::vector<CalibrationRun> runs;
  for (const CalibrationRun& r : exact_runs(p))
    for (double f : {1.08, 0.92}) {
      CalibrationRun x = r;
      for (Mat3& S : x.S)
        S *= f;
      runs.push_back(x);
    }
  const RunScatter rs = replicate_scatter(runs);
  std::printf("replicates: %zu groups of %zu runs, scatter %.4f (sigma_xz %.4f, pressure %.4f), "
              "jackknife %.4f\n",
              rs.groups, rs.runs, rs.value, rs.shear, rs.pressure, rs.jackknife);
  EXPECT_EQ(rs.groups, 3u);
  EXPECT_EQ(rs.runs, 6u);
  // The pressure is well measured (its jackknife is < 1% of the total); the fixture's total
  // sigma_xz nearly cancels between the bins (-3e-4 at gd = 1), so its relative scatter is not
  // (jackknife 7%), and the estimate subtracts that.
  EXPECT_NEAR(rs.pressure, std::sqrt(2.0) * 0.08, 0.002);
  EXPECT_LE(rs.shear, std::sqrt(2.0) * 0.08);
  EXPECT_NEAR(rs.value, std::sqrt(0.5 * (rs.shear * rs.shear + rs.pressure * rs.pressure)), 1e-15);
  EXPECT_EQ(replicate_scatter(exact_runs(p)).groups, 0u); // no replicates
  CalibrationOptions replicates;
  replicates.run_scatter = -1.0; // --run-scatter replicates
  const Calibration c = calibrate(runs, replicates);
  EXPECT_NEAR(c.run_scatter, rs.value, 1e-15);
  const Calibration plain = calibrate(runs); // the default: none
  EXPECT_EQ(plain.run_scatter, 0.0);
  std::printf("spectrum chi2/dof: with the run-to-run scatter %.3g, without %.3g\n",
              c.residuals[4].per_dof(), plain.residuals[4].per_dof());
  EXPECT_LT(c.residuals[4].per_dof(), 1.5);
  EXPECT_GT(plain.residuals[4].per_dof(), 5.0);
  for (double gd : {0.5, 1.0, 2.0}) {
    const SteadySpectrum t = steady_spectrum(p, gd), f = steady_spectrum(c.parameters, gd);
    const double xz = t.total()(0, 2), pr = -t.total().trace() / 3.0;
    std::printf("gd %g: sigma_xz %.5g (truth %.5g), pressure %.5g (truth %.5g)\n", gd,
                f.total()(0, 2), xz, -f.total().trace() / 3.0, pr);
    EXPECT_NEAR(f.total()(0, 2), xz, 0.01 * std::abs(xz)) << gd;
    EXPECT_NEAR(-f.total().trace() / 3.0, pr, 0.01 * pr) << gd;
  }
  EXPECT_NE(c.report.find("run-to-run scatter from 6 runs at 3 shear rate(s)"), std::string::npos);
}

TEST(FlowCurve, QuasiStaticFormationKeepsTheLongAgePopulationBounded) {
  // docs/theory.md 3.4, 10.7: the long bins break at gamma_dot_eq / c_s (Eq. 23), so the steady
  // long-age population is nu(gd) x (survival of the short bins) x c_s / gd. With the fitted
  // power law nu = nu_1 gd^0.8 extrapolated below the slowest run (0.5) it grows as gd^-0.2 as
  // gd -> 0 (negative control, --quasi-static-formation off); with formation per unit strain
  // constant there (the default) it stays at its value at 0.5. Both fits are the same at the
  // calibrated rates (same chi2), and the report shows the flow curve.
  Parameters p = truth();
  p.formation_exponent = 0.8;
  const std::vector<CalibrationRun> runs = exact_runs(p);
  CalibrationOptions off;
  off.quasistatic_formation = false;
  const Calibration plain = calibrate(runs, off);
  const Calibration c = calibrate(runs, CalibrationOptions{});
  EXPECT_EQ(c.parameters.formation_quasistatic_rate, 0.5);
  EXPECT_EQ(plain.parameters.formation_quasistatic_rate, 0.0);
  EXPECT_NEAR(c.residuals[4].chi2, plain.residuals[4].chi2,
              1e-9 * std::max(1.0, plain.residuals[4].chi2));
  EXPECT_NE(c.report.find("steady flow curve on [0.0001, 4]"), std::string::npos) << c.report;
  auto long_population = [](const Parameters& q, double gd) {
    const SteadySpectrum s = steady_spectrum(q, gd);
    double n = 0.0;
    for (std::size_t k = q.short_bins(); k < q.bins(); ++k)
      n += s.n[k];
    return n;
  };
  const double at_q = long_population(c.parameters, 0.5),
               plain_q = long_population(plain.parameters, 0.5);
  EXPECT_NEAR(at_q, plain_q, 1e-12 * plain_q);
  for (double gd : {1e-4, 1e-3, 1e-2, 0.1}) {
    const double eq = std::sqrt(gd * gd + p.shear_rate_min * p.shear_rate_min),
                 eq_q = std::sqrt(0.25 + p.shear_rate_min * p.shear_rate_min);
    const double qs = long_population(c.parameters, gd), pl = long_population(plain.parameters, gd);
    std::printf("gd %g: long-age population quasi-static %.6g, power law %.6g (x %.4g, "
                "(gd/0.5)^-0.2 = %.4g)\n",
                gd, qs, pl, pl / plain_q, std::pow(eq / eq_q, -0.2));
    EXPECT_NEAR(qs, at_q, 1e-9 * at_q) << gd;
    EXPECT_NEAR(pl / plain_q, std::pow(eq / eq_q, -0.2), 1e-9 * pl / plain_q) << gd;
  }
}

TEST(FlowCurve, TheMonotoneConstraintHoldsAFallingFlowCurveUp) {
  // docs/theory.md 10.7: with the power law extrapolated below the slowest run (0.5) and
  // beta = 0.8, the exact law's long-age stress grows as gd^-0.2 as gd -> 0, so its flow curve
  // falls over [1e-4, 0.5] (8.4e-3 to 7.2e-4; the test law's shear stress is small and changes
  // sign by gd = 4). Unconstrained the fit reproduces that law exactly (negative
  // control: the same fall, chi2 ~ 0). With --flow-curve monotone the stage-2 parameters are
  // solved under sigma_xz(r_{i+1}) >= (r_{i+1}/r_i)^s sigma_xz(r_i) on the report's rates: the
  // fitted curve never falls (s = 0) or rises at least as fast as gd^s (s = 0.02); constraints
  // bind and the misfit grows, which it must, since the data are the falling law's.
  Parameters p = truth();
  p.formation_exponent = 0.8;
  const std::vector<CalibrationRun> runs = exact_runs(p);
  CalibrationOptions free_curve;
  free_curve.quasistatic_formation = false;
  const Calibration plain = calibrate(runs, free_curve);
  ASSERT_GT(plain.flow.shear_drop, 0.05) << plain.report;
  std::printf("unconstrained: sigma_xz %.6g (1e-4), %.6g (0.5), %.6g (%g); largest fall %.3g from "
              "%g to %g\n",
              plain.flow.shear.front(), flow_curve(plain.parameters, {0.5}).shear[0],
              plain.flow.shear.back(), plain.flow.rate.back(), plain.flow.shear_drop,
              plain.flow.shear_drop_from, plain.flow.shear_drop_to);
  EXPECT_TRUE(plain.flow_binding.empty());
  for (double slope : {0.0, 0.02}) {
    CalibrationOptions o = free_curve;
    o.monotone_flow_curve = true;
    o.flow_curve_min_slope = slope;
    const Calibration c = calibrate(runs, o);
    const FlowCurve& f = c.flow;
    std::printf("min slope %g: sigma_xz %.6g (1e-4) ... %.6g (%g), %zu constraints bind; spectrum "
                "chi2 %.4g (unconstrained %.3g, fall %.3g)\n",
                slope, f.shear.front(), f.shear.back(), f.rate.back(), c.flow_binding.size(),
                c.residuals[4].chi2, plain.residuals[4].chi2, plain.flow.shear_drop);
    EXPECT_FALSE(c.flow_binding.empty());
    EXPECT_GT(c.residuals[4].chi2, plain.residuals[4].chi2 + 1.0);
    for (std::size_t i = 0; i + 1 < f.rate.size(); ++i)
      EXPECT_GE(f.shear[i + 1],
                std::pow(f.rate[i + 1] / f.rate[i], slope) * f.shear[i] * (1.0 - 1e-8))
          << "slope " << slope << " at " << f.rate[i];
    EXPECT_NE(c.report.find("flow curve held non-decreasing"), std::string::npos);
    for (long i = 0; i < c.covariance.rows(); ++i)
      EXPECT_TRUE(std::isfinite(c.covariance(i, i)) && c.covariance(i, i) >= 0.0) << i;
  }
}

TEST(FlowCurve, TheCalibratedQuickTierLawDoesNotWeakenInShear) {
  // The law fitted to the quick tier's DEM runs (tests/coupling/data/quick_tier_law.prm; formation
  // exponent 0.786 +- 0.136 over the rates 0.025-0.2). With its quasi-static formation below
  // 0.025 (3.4) the steady sigma_xz rises with the rate over [1e-5, 0.4] (a fall below 1e-6 of the
  // stress would be the closed form's round-off) and tends to a rate-independent yield stress;
  // negative control: the same law with the power law extrapolated (gamma_q = 0) falls from
  // ~313 at 1e-5 to its minimum near 0.02 (10.7), the rate weakening that made the quasi-static
  // Couette cell ill-posed. The pressure dips by < 1% at 1e-4-5e-3 (reported, 10.7).
  Parameters p = read_file(ENDURING_TEST_DATA_DIR "/quick_tier_law.prm");
  ASSERT_EQ(p.formation_quasistatic_rate, 0.025);
  const std::vector<double> rates = log_rates(1e-5, 0.4, 8);
  const FlowCurve f = flow_curve(p, rates);
  Parameters power = p;
  power.formation_quasistatic_rate = 0.0;
  const FlowCurve g = flow_curve(power, rates);
  std::printf("quasi-static formation: sigma_xz %.5g (1e-5) ... %.5g (0.4), largest fall %.3g; "
              "pressure %.5g ... %.5g, largest fall %.3g from %.3g to %.3g\n",
              f.shear.front(), f.shear.back(), f.shear_drop, f.pressure.front(), f.pressure.back(),
              f.pressure_drop, f.pressure_drop_from, f.pressure_drop_to);
  std::printf("power law extrapolated: sigma_xz %.5g (1e-5) ... %.5g (0.4), largest fall %.3g from "
              "%.3g to %.3g\n",
              g.shear.front(), g.shear.back(), g.shear_drop, g.shear_drop_from, g.shear_drop_to);
  EXPECT_LE(f.shear_drop, 1e-6);
  EXPECT_GT(f.shear.front(), 0.0);
  EXPECT_GT(g.shear_drop, 0.5);
  EXPECT_LT(g.shear_drop_to, 0.05);
  // Above the slowest run the two laws are the same.
  for (std::size_t i = 0; i < rates.size(); ++i)
    if (rates[i] >= 0.025) {
      EXPECT_EQ(f.shear[i], g.shear[i]) << rates[i];
    }
  EXPECT_LT(f.pressure_drop, 0.01);
}

TEST(Calibration, TheClosureBeforeUnloadingCannotFitDataWithUnloading) {
  // Negative control: the same data (stress-loss rates through breaks 10% of the stress rates,
  // errors 0.3-3%) fitted with the old closure (u_k = 0, c_S = c_s, no collisional pressure)
  // leave residuals far above their errors, and with u_k alone (no q_k, c_S = c_s) still above;
  // the full closure fits them to round-off (previous test). chi2/dof of the spectrum must
  // exceed 10 for the old closure: the exact fit has chi2/dof < 1e-10.
  const Parameters p = truth();
  std::vector<CalibrationRun> runs;
  std::mt19937_64 rng(1);
  for (double gd : {0.5, 1.0, 2.0}) {
    CalibrationRun r = forward_run(p, gd, truth_unloading());
    const CalibrationRun with_errors = noisy(r, rng);
    r.S_error = with_errors.S_error;
    r.hazard_error = with_errors.hazard_error;
    r.stress_rate_error = with_errors.stress_rate_error;
    r.formation_error = with_errors.formation_error;
    runs.push_back(r);
  }
  CalibrationOptions old;
  old.fit_unloading = old.fit_stress_weissenberg = old.fit_pressure = false;
  const Calibration c = calibrate(runs, old);
  CalibrationOptions unloading_only = old;
  unloading_only.fit_unloading = true;
  const Calibration u = calibrate(runs, unloading_only);
  const Calibration full = calibrate(runs);
  auto per_dof = [](const Calibration& x) { return x.residuals[4].per_dof(); };
  std::printf("spectrum chi2/dof: old closure %.3g, unloading only %.3g, full closure %.3g\n",
              per_dof(c), per_dof(u), per_dof(full));
  EXPECT_EQ(c.residuals[4].quantity.rfind("stress spectrum", 0), 0u);
  EXPECT_GT(per_dof(c), 10.0);
  EXPECT_GT(per_dof(u), 2.0);
  EXPECT_LT(per_dof(full), 1e-10);
  EXPECT_TRUE(c.parameters.pressure_rate.empty());
  EXPECT_EQ(c.parameters.c_S, 0.0);
}

TEST(Calibration, IntervalsCoverTheTruthAndPredictAHeldOutRate) {
  // 100 noisy synthetic data sets at gd = 0.5, 1, 2 from the known law. For each, the fit's 95%
  // intervals are checked against the truth, and its prediction of gd = 4 (held out) against a
  // noisy data set there: |prediction - data| <= 1.96 sqrt(se_prediction^2 + se_data^2).
  // Coverage must be 88-99% (binomial, 100 trials at p = 0.95: 1.8 sd above, 3.2 below).
  const Parameters p = truth();
  std::vector<CalibrationRun> exact;
  for (double gd : {0.5, 1.0, 2.0})
    exact.push_back(forward_run(p, gd, truth_unloading()));
  const CalibrationRun held_exact = forward_run(p, 4.0, truth_unloading());
  std::mt19937_64 rng(20261214);
  const int sets = 100;
  int cover_cs = 0, cover_nu = 0, cover_beta = 0, cover_all = 0, count_all = 0;
  int cover_rate = 0, cover_scale = 0, cover_onset = 0;
  int group[4] = {0, 0, 0, 0}, per_bin[16] = {};
  // The stiffness scales the design resolves, decided before the trials from the errors the
  // noise-free fit states (< 20% relative); the others (ages < 0.1, where the onset stress
  // dominates, and the sparse last bins) are noise-limited and reported as such.
  std::vector<std::size_t> resolved, resolved_u, resolved_q;
  {
    std::vector<CalibrationRun> runs = exact;
    std::mt19937_64 r0(1);
    for (auto& r : runs) {
      const CalibrationRun e = noisy(r, r0);
      r.S_error = e.S_error;
      r.n_error = e.n_error;
      r.hazard_error = e.hazard_error;
      r.stress_rate_error = e.stress_rate_error;
      r.formation_error = e.formation_error;
    }
    const Calibration c0 = calibrate(runs);
    for (std::size_t k = 0; k < p.short_bins(); ++k)
      if (c0.unloading_rate_error[k] < 0.2 * truth_unloading()[k])
        resolved_u.push_back(k);
    for (std::size_t k = 0; k < p.bins(); ++k)
      if (p.pressure_rate[k] > 0.0 && c0.pressure_rate_error[k] < 0.2 * p.pressure_rate[k])
        resolved_q.push_back(k);
    for (std::size_t k = 0; k < p.bins(); ++k) {
      if (c0.stiffness_scale_error[k] < 0.2 * p.stiffness_scale[k])
        resolved.push_back(k);
      // A scale the data cannot resolve (error above 60%, or held at the bound) is reported.
      if (!(c0.stiffness_scale_error[k] <= 0.6 * c0.parameters.stiffness_scale[k])) {
        EXPECT_TRUE(c0.noise_limited[k]) << "bin " << k;
      }
    }
    ASSERT_GE(resolved.size(), 8u);
    ASSERT_GE(resolved_u.size(), 3u);
    ASSERT_GE(resolved_q.size(), 1u);
  }
  int cover_cS = 0, group_u = 0, group_q = 0;
  int held_xz = 0, held_p = 0, held_nu = 0, wrong_xz = 0;
  const std::size_t probe_scale = 8; // [2, 3): well measured
  for (int s = 0; s < sets; ++s) {
    std::vector<CalibrationRun> runs;
    for (const auto& e : exact)
      runs.push_back(noisy(e, rng));
    const Calibration c = calibrate(runs);
    const Parameters& q = c.parameters;
    cover_cs += q.c_s >= 0.0 && p.c_s >= c.c_s_lo && p.c_s <= c.c_s_hi;
    cover_cS += p.c_S >= c.c_S_lo && p.c_S <= c.c_S_hi;
    for (std::size_t k : resolved_u)
      group_u += covers(truth_unloading()[k], c.unloading_rate[k], c.unloading_rate_error[k]);
    for (std::size_t k : resolved_q)
      group_q += covers(p.pressure_rate[k], q.pressure_rate[k], c.pressure_rate_error[k]);
    cover_nu +=
        covers(p.formation_coefficient, q.formation_coefficient, c.formation_coefficient_error);
    cover_beta += covers(p.formation_exponent, q.formation_exponent, c.formation_exponent_error);
    cover_rate += covers(p.population_rate[3], q.population_rate[3], c.population_rate_error[3]);
    cover_scale += covers(p.stiffness_scale[probe_scale], q.stiffness_scale[probe_scale],
                          c.stiffness_scale_error[probe_scale]);
    cover_onset += covers(p.onset_stress(0, 2), q.onset_stress(0, 2), c.onset_error(0, 2));
    // Pooled over every parameter whose data are not noise-limited in the truth.
    for (std::size_t k = 0; k < p.short_bins(); ++k) {
      group[0] += covers(p.population_rate[k], q.population_rate[k], c.population_rate_error[k]);
      group[1] += covers(p.stress_rate[k], q.stress_rate[k], c.stress_rate_error[k]);
    }
    for (std::size_t k : resolved) {
      const bool in =
          covers(p.stiffness_scale[k], q.stiffness_scale[k], c.stiffness_scale_error[k]);
      per_bin[k] += in;
      group[2] += in;
    }
    for (int i = 0; i < 3; ++i)
      group[3] += covers(p.onset_stress(i, i), q.onset_stress(i, i), c.onset_error(i, i));
    count_all += 2 * int(p.short_bins()) + int(resolved.size()) + 3;

    const CalibrationRun held = noisy(held_exact, rng);
    Mat3 data = Mat3::Zero(), data_var = Mat3::Zero();
    for (std::size_t k = 0; k < held.S.size(); ++k) {
      data += held.S[k];
      data_var += held.S_error[k].cwiseProduct(held.S_error[k]);
    }
    const Prediction pr = predict(c, 4.0);
    auto inside = [](double pred, double se_pred, double d, double se_d) {
      return std::abs(pred - d) <= 1.959964 * std::sqrt(se_pred * se_pred + se_d * se_d);
    };
    held_xz += inside(pr.total(0, 2), pr.total_error(0, 2), data(0, 2), std::sqrt(data_var(0, 2)));
    const double dp = -data.trace() / 3.0, se_dp = std::sqrt(data_var.trace()) / 3.0;
    held_p += inside(pr.pressure, pr.pressure_error, dp, se_dp);
    held_nu += inside(pr.formation, pr.formation_error, held.formation, held.formation_error);
    // Negative control: the same law with the formation exponent 0.2 higher (nu 32% higher at
    // gd = 4, 15% at gd = 2) mispredicts the held-out pressure.
    Eigen::VectorXd th = c.theta;
    th(long(2 * c.short_bins + 2)) += 0.2;
    Calibration wrong = c;
    wrong.theta = th;
    wrong.parameters = c.parameters_of(th);
    const Prediction pw = predict(wrong, 4.0);
    wrong_xz += inside(pw.pressure, pr.pressure_error, dp, se_dp);
  }
  for (std::size_t k : resolved)
    std::printf("coverage g_%zu: %d\n", k, per_bin[k]);
  const double cov_u = double(group_u) / (double(resolved_u.size()) * sets);
  const double cov_q = double(group_q) / (double(resolved_q.size()) * sets);
  for (std::size_t k : resolved_u)
    std::printf("resolved u_%zu ", k);
  for (std::size_t k : resolved_q)
    std::printf("resolved q_%zu ", k);
  std::printf("\nclosure: c_S %d of %d; unloading rates u_k (%zu resolved bins) %.3f; collisional "
              "pressure rates q_k (%zu resolved bins) %.3f\n",
              cover_cS, sets, resolved_u.size(), cov_u, resolved_q.size(), cov_q);
  // Pooled over n = 100 x bins intervals (not independent within a data set): binomial sd at
  // p = 0.95 is 0.022/sqrt(bins) or less; 0.88-0.99 is > 3 sd below and ~1.8 sd above for one bin.
  EXPECT_GE(cov_u, 0.88);
  EXPECT_LE(cov_u, 0.99);
  EXPECT_GE(cov_q, 0.88);
  EXPECT_LE(cov_q, 0.99);
  cover_all = group[0] + group[1] + group[2] + group[3];
  const double all = double(cover_all) / count_all;
  std::printf("pooled coverage by group: 1/tau_g %.3f, 1/tau_S %.3f, resolved g_k %.3f, onset "
              "diagonal %.3f\n",
              group[0] / (7.0 * sets), group[1] / (7.0 * sets),
              group[2] / (double(resolved.size()) * sets), group[3] / (3.0 * sets));
  std::printf("coverage of 95%% intervals over %d data sets: c_s %d, nu_1 %d, beta %d, "
              "1/tau_g,3 %d, g_8 %d, onset_xz %d; pooled %.3f of %d\n"
              "held-out gd = 4 within stated uncertainty: sigma_xz %d, pressure %d, nu %d; "
              "formation exponent + 0.2: pressure %d\n",
              sets, cover_cs, cover_nu, cover_beta, cover_rate, cover_scale, cover_onset, all,
              count_all, held_xz, held_p, held_nu, wrong_xz);
  for (int v : {cover_cs, cover_cS, cover_nu, cover_beta, cover_rate, cover_scale, cover_onset,
                held_xz, held_p, held_nu}) {
    EXPECT_GE(v, 88);
    EXPECT_LE(v, 99);
  }
  EXPECT_GE(all, 0.88);
  EXPECT_LE(all, 0.99);
  EXPECT_LT(wrong_xz, 50);
}

namespace {

std::string slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

/// A run file with /age_statistics but only some of the datasets the fit needs.
std::string partial_run_file(const std::string& name, double shear_rate) {
  const std::string path = ::testing::TempDir() + name;
  h5::File f = h5::File::create(path);
  const h5::Location g = f.group("age_statistics");
  AgePartition::standard().write(g, "age_partition");
  g.attr("shear_rate", shear_rate);
  g.attr("particles", std::int64_t(500));
  g.attr("volume", 1000.0);
  g.attr("tail_start", 2.0);
  const std::size_t K = AgePartition::standard().size();
  g.write("spectrum/n", std::vector<double>(K, 0.1));
  g.write("spectrum/S", std::vector<double>(9 * K, -0.1), h5::Shape{K, 3, 3});
  f.commit();
  return path;
}

} // namespace

TEST(FitMain, MissingDatasetsAreNamedInOneLineAndNothingIsOverwritten) {
  const std::string run = partial_run_file("fit_partial.h5", 0.1);
  try {
    read_calibration_run(run);
    FAIL() << "a run file without the statistics was accepted";
  } catch (const InputError& e) {
    const std::string m = e.what();
    EXPECT_EQ(m.find('\n'), std::string::npos);
    EXPECT_NE(m.find("/age_statistics/spectrum/S_error"), std::string::npos) << m;
    EXPECT_NE(m.find("/age_statistics/spectrum/breakage_rate"), std::string::npos) << m;
    EXPECT_NE(m.find("/age_statistics/rates/formation"), std::string::npos) << m;
    EXPECT_EQ(m.find("/age_statistics/spectrum/n,"), std::string::npos) << m; // present
  }
  const std::string out = ::testing::TempDir() + "fit_keep.prm";
  {
    std::ofstream keep(out);
    keep << "keep\n";
  }
  EXPECT_EQ(fit_main({run, "-o", out, "--quiet"}), exit_bad_input);
  EXPECT_EQ(slurp(out), "keep\n");
  EXPECT_FALSE(std::ifstream(out + ".part").good());
  // Not an HDF5 file; no output given; an unknown option; a bad option value.
  EXPECT_EQ(fit_main({out, "-o", out}), exit_bad_input);
  EXPECT_EQ(fit_main({run}), exit_bad_input);
  EXPECT_EQ(fit_main({run, "-o", out, "--frobnicate"}), exit_bad_input);
  EXPECT_EQ(fit_main({run, "-o", out, "--stiffness", "plastic"}), exit_bad_input);
  EXPECT_EQ(slurp(out), "keep\n");
  // A window without shear cannot calibrate Eq. 23.
  const std::string rest = partial_run_file("fit_rest.h5", 0.0);
  EXPECT_THROW(read_calibration_run(rest), InputError);
}

TEST(FitMain, RunsThatCannotBeCombinedAreRefused) {
  const Parameters p = truth();
  std::mt19937_64 rng(3);
  CalibrationRun a = noisy(forward_run(p, 1.0, truth_unloading()), rng);
  CalibrationRun b = a;
  b.partition = AgePartition({0.01, 0.1, 1, 2, 4, 8, 16});
  EXPECT_THROW(calibrate({a, b}), InputError);
  // No long-age breaks: c_s cannot be fitted.
  CalibrationRun c = a;
  for (std::size_t k = p.short_bins(); k < p.bins(); ++k)
    c.hazard[k] = c.hazard_error[k] = 0.0;
  EXPECT_THROW(calibrate({c}), InputError);
  // A long-age boundary beyond the last edge leaves no long bin.
  CalibrationOptions o;
  o.long_age = 100.0;
  EXPECT_THROW(calibrate({a}, o), InputError);
}

TEST(FitMain, WritesLawPrmThatPointReads) {
  // A run file written through the HDF5 layer with every dataset the fit needs (the forward
  // model's values with stated errors), end to end through fit_main.
  const Parameters p = truth();
  std::mt19937_64 rng(5);
  const CalibrationRun r = noisy(forward_run(p, 1.0, truth_unloading()), rng);
  const std::string path = ::testing::TempDir() + "fit_full.h5";
  {
    h5::File f = h5::File::create(path);
    const h5::Location g = f.group("age_statistics");
    p.partition.write(g, "age_partition");
    g.attr("shear_rate", 1.0);
    g.attr("particles", std::int64_t(2000));
    g.attr("volume", 1000.0);
    g.attr("tail_start", 1.0);
    const std::size_t K = p.bins();
    auto tensors = [&](const std::vector<Mat3>& v) {
      std::vector<double> out;
      for (const Mat3& m : v)
        for (int i = 0; i < 3; ++i)
          for (int j = 0; j < 3; ++j)
            out.push_back(m(i, j));
      return out;
    };
    const h5::Shape t{K, 3, 3};
    g.write("spectrum/n", r.n);
    g.write("spectrum/n_error", r.n_error);
    g.write("spectrum/S", tensors(r.S), t);
    g.write("spectrum/S_error", tensors(r.S_error), t);
    g.write("spectrum/S_dashpot", tensors(r.S_dashpot), t);
    g.write("spectrum/S_dashpot_error", tensors(r.S_error), t);
    g.write("spectrum/breakage_rate", r.hazard);
    g.write("spectrum/breakage_rate_error", r.hazard_error);
    g.write("spectrum/breaks", std::vector<double>(K, 100.0));
    g.write("spectrum/exposure", std::vector<double>(K, 10.0));
    g.write("spectrum/inverse_tau_S_pressure", r.stress_rate);
    g.write("spectrum/inverse_tau_S_pressure_error", r.stress_rate_error);
    std::vector<Mat3> nn;
    std::vector<double> n4;
    for (const Fabric& fab : r.fabric) {
      nn.push_back(fab.nn);
      // stored order: i <= j <= k <= l lexicographic (docs/hdf5.md)
      for (int i = 0; i < 3; ++i)
        for (int j = i; j < 3; ++j)
          for (int k = j; k < 3; ++k)
            for (int l = k; l < 3; ++l)
              n4.push_back(fab.nnnn_mandel()(i == j ? i : 6 - i - j, k == l ? k : 6 - k - l) /
                           ((i == j ? 1.0 : mandel::sqrt2) * (k == l ? 1.0 : mandel::sqrt2)));
    }
    g.write("spectrum/fabric2", tensors(nn), t);
    g.write("spectrum/fabric4", n4, h5::Shape{K, 15});
    // per particle: 2 F / (N T) = nu * 2 V / N
    g.write("rates/formation", std::vector<double>{r.formation * 2.0 * 1000.0 / 2000.0});
    g.write("rates/formation_error",
            std::vector<double>{r.formation_error * 2.0 * 1000.0 / 2000.0});
    f.commit();
  }
  const CalibrationRun back = read_calibration_run(path);
  EXPECT_NEAR(back.formation, r.formation, 1e-12 * r.formation);
  for (std::size_t k = 0; k < p.bins(); ++k)
    for (int m = 0; m < 15; ++m)
      EXPECT_NEAR(back.fabric[k].nnnn[std::size_t(m)], r.fabric[k].nnnn[std::size_t(m)], 1e-12);
  const std::string out = ::testing::TempDir() + "fit_out.prm";
  std::remove(out.c_str());
  ASSERT_EQ(fit_main({path, "-o", out, "--quiet"}), exit_ok);
  const Parameters q = read_file(out);
  EXPECT_NEAR(q.c_s, p.c_s, 0.05 * p.c_s); // one rate, 2% hazards: c_s to a few percent
  EXPECT_EQ(q.formation_exponent, 1.0);    // one shear rate: beta is not fitted
  EXPECT_FALSE(std::ifstream(out + ".part").good());
  // --unloading-age strain writes the unloading per strain; without --stiffness-age, or with a
  // value other than time|strain, it is refused and the file kept.
  ASSERT_EQ(fit_main({path, "-o", out, "--quiet", "--stiffness-age", "strain", "--unloading-age",
                      "strain"}),
            exit_ok);
  EXPECT_EQ(read_file(out).unloading_per_strain.size(), p.bins());
  const std::string kept = slurp(out);
  EXPECT_EQ(fit_main({path, "-o", out, "--quiet", "--unloading-age", "strain"}), exit_bad_input);
  EXPECT_EQ(fit_main({path, "-o", out, "--quiet", "--stiffness-age", "strain", "--unloading-age",
                      "shear"}),
            exit_bad_input);
  EXPECT_EQ(slurp(out), kept);
}
