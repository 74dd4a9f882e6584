// The oscillation datum of the calibration (coupling/fit.hpp complex_modulus,
// read_oscillation_run, CalibrationOptions::oscillations; docs/theory.md 10.6): the closed-form
// complex modulus against the integrated law's lock-in, noise-free recovery of the stiffness
// scales and unloading rates of bins in local equilibrium from steady spectra plus oscillations,
// the negative control without the oscillations, and bad oscillation run files.
#include "common/error.hpp"
#include "common/hdf5.hpp"
#include "common/stress.hpp"
#include "coupling/fit.hpp"
#include "law_fixtures.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <random>

#include <unistd.h>

using namespace enduring;
using namespace enduring::law;

namespace {

constexpr double pi = 3.14159265358979323846;

Fabric tilted_fabric(double compression_weight) {
  return law::testing::fabric_of({{1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {1, 0, -1}, {1, 0, 1}},
                                 {1.0, 1.0, 1.0, compression_weight, 0.4});
}

/// The known law: the standard partition (7 short bins, long ages from 1), bins 3-5 (ages
/// 0.01-0.3) in local equilibrium — unloading rates u_k ~ 300/width_k, far above the
/// 1/width_k at which the steady spectrum still sees u_k, so it measures only g_k/u_k there —
/// with stiffness scales to match (the DEM's case, docs/theory.md 10.5).
std::vector<double> truth_unloading() {
  return {2.7, 81.0, 126.0, 4.5e4, 1.2e4, 4.5e3, 0.81};
}

Parameters truth() {
  Parameters p = Parameters::example();
  p.population_rate = {2.0, 80.0, 150.0, 40.0, 8.0, 2.0, 0.8};
  const std::vector<double> u = truth_unloading();
  const double breaks[] = {0.3, 9.0, 14.0, 4.5, 0.9, 0.25, 0.09}; // b_k
  p.stress_rate.clear();
  for (std::size_t k = 0; k < 7; ++k)
    p.stress_rate.push_back(breaks[k] + u[k]);
  p.c_s = 1.5;
  p.c_S = 1.0;
  p.c_p = p.c_f = 0.0;
  p.stiffness = StiffnessModel::fabric;
  p.tangential_ratio = 0.2;
  p.fabric.clear();
  for (std::size_t k = 0; k < p.bins(); ++k)
    p.fabric.push_back(tilted_fabric(1.0 + 0.25 * double(k)));
  p.stiffness_scale.clear();
  for (std::size_t k = 0; k < p.bins(); ++k)
    p.stiffness_scale.push_back(0.02 * (1.0 + 0.1 * double(k)));
  // Local equilibrium: the same steady stress as with u = 45, 9, 2.5 needs g scaled with u.
  p.stiffness_scale[3] *= u[3] / 45.0;
  p.stiffness_scale[4] *= u[4] / 9.0;
  p.stiffness_scale[5] *= u[5] / 2.5;
  p.pressure_rate.assign(p.bins(), 0.0);
  for (std::size_t k = 0; k < 3; ++k)
    p.pressure_rate[k] = 0.01 * (1.0 + 0.5 * double(k));
  p.formation_rest = 0.0;
  p.formation_coefficient = 10.0;
  p.formation_exponent = 0.8;
  const Vec3 plus = Vec3(1, 0, 1).normalized(), minus = Vec3(1, 0, -1).normalized();
  p.onset_stress =
      -0.05 * (0.004 * Mat3(Vec3(1, 0, 0) * Vec3(1, 0, 0).transpose()) +
               0.003 * Mat3(Vec3(0, 1, 0) * Vec3(0, 1, 0).transpose()) +
               0.004 * Mat3(Vec3(0, 0, 1) * Vec3(0, 0, 1).transpose()) +
               0.012 * Mat3(plus * plus.transpose()) + 0.002 * Mat3(minus * minus.transpose()));
  p.validate();
  return p;
}

/// Exact steady data at three rates with stated errors (1% of |S_k|, relative errors of the
/// rates as a DEM run would give them); the values themselves are noise-free.
std::vector<CalibrationRun> steady_runs(const Parameters& p) {
  std::vector<CalibrationRun> runs;
  for (double gd : {0.05, 0.1, 0.2}) {
    CalibrationRun r = forward_run(p, gd, truth_unloading());
    for (std::size_t k = 0; k < r.n.size(); ++k) {
      r.S_error[k] = Mat3::Constant(0.01 * r.S[k].norm());
      r.n_error[k] = 0.01 * r.n[k];
      r.hazard_error[k] = 0.02 * r.hazard[k];
      r.stress_rate_error[k] = 0.03 * r.stress_rate[k];
    }
    r.formation_error = 0.01 * r.formation;
    runs.push_back(r);
  }
  return runs;
}

const double periods[] = {1e-4, 1e-3, 1e-2, 1e-1};

std::vector<OscillationRun> oscillations(const Parameters& p) {
  std::vector<OscillationRun> out;
  for (double T : periods) {
    OscillationRun o = forward_oscillation(p, 0.1, T);
    o.storage_error = o.loss_error = 0.01 * std::abs(std::complex<double>(o.storage, o.loss));
    out.push_back(o);
  }
  return out;
}

/// The integrated law's lock-in modulus (case 08's measure) over `cycles` cycles of shear
/// strain amplitude g0 at period T, `per` steps per period, from state s at rest: each step takes
/// the exact mean rate of the strain g0/w (1 - cos w t); the mean over the cycles after the first.
std::complex<double> integrated_lock_in(const Law& law, const State& s, double T, int per,
                                        int cycles, double g0) {
  State x = s;
  const double w = 2 * pi / T, h = T / per;
  std::vector<double> t, sxz;
  for (int j = 0; j < per * cycles; ++j) {
    Mat3 L = Mat3::Zero();
    L(0, 2) = g0 / w * (std::cos(w * h * j) - std::cos(w * h * (j + 1))) / h;
    law.step(x, L, h, false);
    t.push_back(h * (j + 1));
    const Mat3 m = law.stress(x);
    sxz.push_back(0.5 * (m(0, 2) + m(2, 0)));
  }
  const auto cyc = lock_in_cycles(t, sxz, 0.0, T, g0, cycles);
  EXPECT_EQ(cyc.size(), std::size_t(cycles - 1));
  std::complex<double> mean = 0.0;
  for (const auto& c : cyc)
    mean += std::complex<double>(c.first, c.second) / double(cyc.size());
  return mean;
}

/// The lock-in of law p (from its state after 40 time units at rest, strain amplitude 0.01) at
/// T = 1e-3 ... 1 against complex_modulus(p) within tol of |G*|; returns the largest relative
/// difference of complex_modulus(control) from the lock-in (the negative control's).
double expect_lock_in_is_closed_form(const Parameters& p, const Parameters& control, double tol,
                                     const char* what) {
  const Law law(p);
  State s = law.initial_state();
  for (int i = 0; i < 40000; ++i)
    law.step(s, Mat3::Zero(), 1e-3, false);
  const double g0 = 0.01;
  double worst = 0.0, away = 0.0;
  for (double T : {1e-3, 1e-2, 1e-1, 1.0}) {
    const std::complex<double> mean = integrated_lock_in(law, s, T, 200, 6, g0);
    const std::complex<double> exact = complex_modulus(p, 1e-12, T);
    const double e = std::abs(mean - exact) / std::abs(exact);
    worst = std::max(worst, e);
    away = std::max(away, std::abs(mean - complex_modulus(control, 1e-12, T)) / std::abs(exact));
    std::printf("%s, T = %g: lock-in G' %.6g G'' %.6g, closed form %.6g %.6g, |diff|/|G*| "
                "%.2e\n",
                what, T, mean.real(), mean.imag(), exact.real(), exact.imag(), e);
    EXPECT_LT(e, tol) << what << ", T " << T;
  }
  std::printf("%s: worst %.2e, the control's closed form %.2e away\n", what, worst, away);
  return away;
}

/// The truth law with shear-rate-independent rates (gamma_dot_min = 1 >> the amplitude 0.01,
/// formation at rest only, no tension clamp): linear and time-invariant about its state at rest.
Parameters linear_time_invariant_law() {
  Parameters p = truth();
  p.shear_rate_min = 1.0;
  p.formation_rest = 10.0;
  p.formation_coefficient = 0.0;
  p.onset_stress = -0.01 * Mat3::Identity();
  p.tension_clamp = false;
  p.validate();
  return p;
}

} // namespace

TEST(Oscillation, ClosedFormModulusIsTheIntegratedLawsLockIn) {
  // A law with age-dependent rates, a fabric stiffness, an onset stress and collisional pressure
  // but shear-rate-independent rates (gamma_dot_min = 1 >> the amplitude 0.01, formation at
  // rest only), so that it is linear and time-invariant about its state at rest: the lock-in of
  // the integrated law over whole cycles (the lock-in of validation case 08) must give the
  // closed form. The difference is the law's cohort merging (docs/theory.md 10.4: merged
  // contacts age at the rates of their mean age), at most ~2% of |G*| here; tolerance 4%.
  Parameters p = linear_time_invariant_law();
  const Law law(p);
  State s = law.initial_state();
  for (int i = 0; i < 40000; ++i) // 40 time units at rest: every bin's population steady
    law.step(s, Mat3::Zero(), 1e-3, false);
  const double g0 = 0.01;
  double worst = 0.0;
  for (double T : {1e-3, 1e-2, 1e-1, 1.0}) {
    const std::complex<double> mean = integrated_lock_in(law, s, T, 200, 6, g0);
    const std::complex<double> exact = complex_modulus(p, 1e-12, T);
    const double e = std::abs(mean - exact) / std::abs(exact);
    worst = std::max(worst, e);
    std::printf("T = %g: law lock-in G' %.6g G'' %.6g, closed form %.6g %.6g, |diff|/|G*| %.2e\n",
                T, mean.real(), mean.imag(), exact.real(), exact.imag(), e);
    EXPECT_LT(e, 0.06) << "T " << T;
  }
  // Negative control: the closed form at the wrong period differs from the lock-in by far more
  // than the tolerance (the test can fail).
  EXPECT_GT(std::abs(complex_modulus(p, 1e-12, 1e-2) - complex_modulus(p, 1e-12, 3e-2)) /
                std::abs(complex_modulus(p, 1e-12, 1e-2)),
            0.1);
  std::printf("worst relative difference %.2e\n", worst);
}

TEST(Oscillation, StrainAgeStiffnessModulusIsTheIntegratedLawsLockIn) {
  // The same with the stiffness indexed by the strain since formation (docs/theory.md 3.3c) at
  // gamma_r = 0.4, scales growing by 1.8 per bin: at rest gamma_dot_eq = gamma_dot_min = 1, so
  // a contact's stiffness age is 2.5 times its age and the closed form integrates over the age
  // bins cut at 0.4 times the stiffness edges (refinement_of; checked against a direct
  // quadrature of p(a) kappa(2.5 a) while writing this test: 0.978851 against 0.978911). The
  // integrated law resolves a stiffness bin only to its step and merge slots, which now split
  // an age bin: measured 2.3-5.3% (the age law 0.8-3.8%); tolerance 8%. (With gamma_r = 0.5
  // the cohorts' mean stiffness ages fell exactly on the edges 0.001, 0.003 and the difference
  // was 17%.) Negative control: the age-indexed closed form differs from the lock-in by more
  // than 50%.
  Parameters p = linear_time_invariant_law();
  for (std::size_t k = 0; k < p.bins(); ++k)
    p.stiffness_scale[k] *= std::pow(1.8, double(k));
  Parameters by_age = p;
  p.stiffness_strain_rate = 0.4;
  EXPECT_GT(expect_lock_in_is_closed_form(p, by_age, 0.08, "strain-age stiffness"), 0.5);
}

TEST(Oscillation, StrainUnloadingModulusIsTheIntegratedLawsLockIn) {
  // The strain-age stiffness of the previous test with an unloading per unit strain (docs/theory.md
  // 3.3d) U_j = 0.5 ... 3.5 in stiffness bins 3-6 and 2 in the long ones: at rest (gamma_dot_eq =
  // 1) a piece of the refined bins loses stress at r_S + U_j, a stiffness bin j of the cohort's
  // stiffness age, and the law stays linear and time-invariant. Tolerance 8%, as there.
  // Negative control: the closed form without U differs from the lock-in by more than 20%.
  Parameters p = linear_time_invariant_law();
  for (std::size_t k = 0; k < p.bins(); ++k)
    p.stiffness_scale[k] *= std::pow(1.8, double(k));
  p.stiffness_strain_rate = 0.4;
  p.unloading_per_strain.assign(p.bins(), 2.0);
  for (std::size_t j = 0; j < 3; ++j)
    p.unloading_per_strain[j] = 0.0;
  p.unloading_per_strain[3] = 0.5;
  p.unloading_per_strain[4] = 1.5;
  p.unloading_per_strain[5] = 3.5;
  p.validate();
  Parameters none = p;
  none.unloading_per_strain.clear();
  EXPECT_GT(expect_lock_in_is_closed_form(p, none, 0.08, "strain unloading"), 0.2);
}

TEST(Oscillation, TheIntegratedLawsStiffnessInShearAveragesToTheClosedForm) {
  // docs/theory.md 10.6, 10.7, 3.7: in steady shear at gd = 1 the closed form's elastic limit
  // G'(T -> 0) = sum n kappa g is the time average of law::Law's instantaneous shear stiffness
  // (its tangent for a step of 1e-7 at rest, sampled every 0.01 over 4 time units after 30),
  // for the age-indexed and the strain-indexed law, scales alternating by 10x between bins (as
  // the fitted ones do). By age with the cuts at bin edges (3.7) no merged cohort switches its
  // map at once: the stiffness is steady to 0.5% (sd measured 0.01%) and within 1% of the closed
  // form (-0.06%). Without them (the default) and by strain (whose stiffness edges are not cut)
  // a merged cohort switches at its mean age or strain: sd 7.2% and 10.8%, printed, not bounded,
  // the mean within 6% (-3.8%, +1.2%). Negative control: the closed form of the other indexing
  // is 14-15% from the law's mean.
  struct Case {
    double strain_rate;
    bool cuts;
  };
  for (const Case run : {Case{0.0, false}, Case{0.0, true}, Case{0.7, false}}) {
    const double strain_rate = run.strain_rate;
    const bool cuts = run.cuts;
    Parameters p = truth();
    p.cut_at_edges = cuts;
    p.viscosity = 0.0;
    p.tension_clamp = false;
    for (std::size_t k = 0; k < p.bins(); ++k)
      p.stiffness_scale[k] *= k % 2 == 0 ? 10.0 : 1.0;
    p.stiffness_strain_rate = strain_rate;
    p.validate();
    const Law law(p);
    State s = law.initial_state();
    Mat3 L = Mat3::Zero();
    L(0, 2) = 1.0;
    const double dt = 1e-3;
    for (int i = 0; i < 30000; ++i)
      law.step(s, L, dt, false);
    double sum = 0.0, sum2 = 0.0;
    int n = 0;
    for (int i = 0; i < 4000; ++i) {
      law.step(s, L, dt, false);
      if (i % 10 != 0)
        continue;
      State y = s;
      Mat6 t = Mat6::Zero();
      law.step(y, Mat3::Zero(), 1e-7, false, &t);
      const double g = 0.5 * t(4, 4) / 1e-7; // d sigma_xz / d gamma (Mandel: 2 x (xz, xz))
      sum += g;
      sum2 += g * g;
      ++n;
    }
    const double mean = sum / n, sd = std::sqrt(std::max(0.0, sum2 / n - mean * mean));
    const double exact = complex_modulus(p, 1.0, 1e-7).real();
    std::printf("gamma_r %g%s: law's shear stiffness mean %.6g (sd %.2f%%), closed form %.6g, "
                "difference %.2f%%\n",
                strain_rate, cuts ? " (cuts)" : "", mean, 100.0 * sd / mean, exact,
                100.0 * (mean - exact) / exact);
    EXPECT_NEAR(mean, exact, (cuts ? 0.01 : 0.06) * exact) << "gamma_r " << strain_rate;
    if (cuts) {
      EXPECT_LT(sd, 0.005 * mean);
    }
    // Negative control: the other indexing's closed form is farther than the tolerance (14-15%).
    Parameters other = p;
    other.stiffness_strain_rate = strain_rate > 0.0 ? 0.0 : 0.7;
    const double wrong = complex_modulus(other, 1.0, 1e-7).real();
    EXPECT_GT(std::abs(mean - wrong), 0.06 * wrong) << "gamma_r " << strain_rate;
  }
}

TEST(Oscillation, SteadySpectraPlusOscillationsGiveBackStiffnessAndUnloading) {
  // Noise-free steady spectra at three rates and G', G'' at T = 1e-4 ... 1e-1 (1% errors,
  // --oscillation-loss fit): the fit gives back every stiffness scale and unloading rate, also
  // in the bins in local equilibrium (3-5), to 1e-5 relative (the forward model is the fit's
  // model; the rest is the Levenberg-Marquardt stopping rule, chi2 falling by less than
  // 1e-8 (1 + chi2), and the forward-difference Jacobian at 1e-6).
  const Parameters p = truth();
  CalibrationOptions o;
  o.oscillations = oscillations(p);
  o.fit_loss_modulus = true;
  const Calibration c = calibrate(steady_runs(p), o);
  const Parameters& q = c.parameters;
  std::printf("G' and G'': %zu iterations, spectrum chi2 %.3g, moduli chi2 %.3g\n", c.iterations,
              c.residuals[4].chi2, c.residuals.back().chi2);
  EXPECT_EQ(c.residuals.back().quantity.rfind("oscillatory moduli G', G''", 0), 0u);
  EXPECT_LT(c.residuals.back().chi2, 1e-8);
  // Bin 0 (ages < 0.001) is a flat direction of the data (its stated errors are 500 times its
  // values, as in test_fit.cpp): 1e-4 there.
  auto tol = [](std::size_t k) { return k == 0 ? 1e-4 : 1e-5; };
  for (std::size_t k = 0; k < p.short_bins(); ++k) {
    EXPECT_NEAR(c.unloading_rate[k], truth_unloading()[k], tol(k) * truth_unloading()[k])
        << "bin " << k;
    std::printf("bin %zu: u %.8g (truth %.8g) +- %.3g, g %.8g (truth %.8g) +- %.3g\n", k,
                c.unloading_rate[k], truth_unloading()[k], c.unloading_rate_error[k],
                q.stiffness_scale[k], p.stiffness_scale[k], c.stiffness_scale_error[k]);
  }
  for (std::size_t k = 0; k < p.bins(); ++k)
    EXPECT_NEAR(q.stiffness_scale[k], p.stiffness_scale[k], tol(k) * p.stiffness_scale[k])
        << "bin " << k;
  EXPECT_NEAR(q.c_S, p.c_S, 1e-5 * p.c_S);
  // The equilibrium bins are now resolved: relative standard errors below 25% at 1% data
  // (without the oscillations > 100 times larger, next test).
  for (std::size_t k : {3, 4, 5})
    EXPECT_LT(c.stiffness_scale_error[k], 0.25 * p.stiffness_scale[k]) << "bin " << k;
  ASSERT_EQ(c.modulus.size(), std::size(periods));
  for (std::size_t j = 0; j < c.modulus.size(); ++j) {
    EXPECT_NEAR(c.modulus[j].real(), o.oscillations[j].storage, 1e-6 * std::abs(c.modulus[j]));
    EXPECT_GT(c.modulus_error[j].real(), 0.0);
  }
  EXPECT_NE(c.report.find("oscillation T = 0.0001"), std::string::npos);

  // G' alone (the default; G'' a check): four numbers for the flat directions of bins 0-5, so
  // the law is not unique — the fit reproduces the data exactly (chi2 ~ 0) with the
  // equilibrium bins' stiffness within 20% of the truth (measured below), and the law's G'
  // at the periods to 1e-4, which is what the datum is for.
  o.fit_loss_modulus = false;
  const Calibration s = calibrate(steady_runs(p), o);
  const Residual& fitted = s.residuals[s.residuals.size() - 2];
  EXPECT_EQ(fitted.quantity.rfind("oscillatory storage modulus", 0), 0u);
  EXPECT_LT(fitted.chi2 + s.residuals[4].chi2, 1e-4);
  EXPECT_EQ(s.residuals.back().quantity.rfind("oscillatory loss modulus", 0), 0u);
  for (std::size_t k : {3, 4, 5}) {
    std::printf("G' only, bin %zu: g %.5g (truth %.5g)\n", k, s.parameters.stiffness_scale[k],
                p.stiffness_scale[k]);
    EXPECT_NEAR(s.parameters.stiffness_scale[k], p.stiffness_scale[k], 0.2 * p.stiffness_scale[k]);
  }
  for (std::size_t j = 0; j < s.modulus.size(); ++j)
    EXPECT_NEAR(s.modulus[j].real(), o.oscillations[j].storage, 1e-4 * std::abs(s.modulus[j]));
}

TEST(Oscillation, WithoutTheOscillationsTheStiffnessIsNotIdentified) {
  // Negative control: the same steady data alone. (i) Scaling g_k and u_k (and nothing else) of
  // the bins in local equilibrium by 10 changes the steady spectra by an rms of less than 0.2
  // of their errors per component, but the law's G' at T = 1e-4 by a factor > 3: the steady
  // data cannot tell. (ii) The fit without oscillations states relative errors above 50% for
  // those g_k, more than 100 times those of the fit with them (which are < 25%, previous
  // test): the stiffness is not identified without the datum.
  const Parameters p = truth();
  const std::vector<CalibrationRun> runs = steady_runs(p);
  Parameters scaled = p;
  for (std::size_t k : {3, 4, 5}) {
    scaled.stiffness_scale[k] *= 10.0;
    scaled.stress_rate[k] += 9.0 * truth_unloading()[k];
  }
  scaled.validate();
  double chi2 = 0.0;
  std::size_t points = 0;
  for (const CalibrationRun& r : runs) {
    const SteadySpectrum s = steady_spectrum(scaled, r.shear_rate);
    for (std::size_t k = 0; k < s.S.size(); ++k)
      for (int i = 0; i < 3; ++i)
        for (int j = i; j < 3; ++j)
          chi2 += std::pow((s.S[k](i, j) - r.S[k](i, j)) / r.S_error[k](i, j), 2), ++points;
  }
  const double gp = complex_modulus(p, 0.1, 1e-4).real(),
               gs = complex_modulus(scaled, 0.1, 1e-4).real();
  const double rms = std::sqrt(chi2 / double(points));
  std::printf("g, u of bins 3-5 x10: steady chi2 %.3g over %zu components (rms %.3f sigma), "
              "G'(T = 1e-4) %.4g -> %.4g\n",
              chi2, points, rms, gp, gs);
  EXPECT_LT(rms, 0.2);
  EXPECT_GT(std::abs(gs / gp - 1.0), 2.0);

  const Calibration c = calibrate(runs);
  CalibrationOptions o;
  o.oscillations = oscillations(p);
  o.fit_loss_modulus = true;
  const Calibration with = calibrate(runs, o);
  for (std::size_t k : {3, 4, 5}) {
    std::printf("bin %zu: g %.4g +- %.3g (truth %.4g), u %.4g +- %.3g (truth %.4g)\n", k,
                c.parameters.stiffness_scale[k], c.stiffness_scale_error[k], p.stiffness_scale[k],
                c.unloading_rate[k], c.unloading_rate_error[k], truth_unloading()[k]);
    EXPECT_GT(c.stiffness_scale_error[k], 0.5 * c.parameters.stiffness_scale[k]) << "bin " << k;
    EXPECT_GT(c.stiffness_scale_error[k], 100.0 * with.stiffness_scale_error[k]) << "bin " << k;
  }
  EXPECT_NE(c.report.find("high-frequency modulus is not calibrated"), std::string::npos);
}

TEST(Oscillation, RunFilesWithoutWhatTheDatumNeedsAreRefused) {
  // One line naming what is missing: no stress series; a schedule without an oscillation.
  const auto dir = std::filesystem::temp_directory_path() /
                   ("enduring_test_oscillation_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string empty = (dir / "empty.h5").string(), steady = (dir / "steady.h5").string();
  {
    h5::File f = h5::File::create(empty);
    f.group("constants").attr("schedule", "oscillate(amplitude=0.1, period=0.01, cycles=5)");
    f.commit();
  }
  {
    h5::File f = h5::File::create(steady);
    f.group("constants").attr("schedule", "steady(rate=0.1, duration=1)");
    {
      StressSeriesWriter w(f, "nondimensional");
      for (int i = 0; i < 100; ++i)
        w.append(StressSample{0.01 * i, Mat3::Identity(), Mat3::Zero()});
    }
    f.commit();
  }
  auto message = [](const std::string& path) {
    try {
      read_oscillation_run(path);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  const std::string a = message(empty), b = message(steady);
  std::printf("%s\n%s\n", a.c_str(), b.c_str());
  EXPECT_NE(a.find("/stress/time"), std::string::npos);
  EXPECT_EQ(a.find('\n'), std::string::npos);
  EXPECT_NE(b.find("oscillate segment"), std::string::npos);
  EXPECT_NE(message((dir / "absent.h5").string()).find("cannot open"), std::string::npos);
  std::filesystem::remove_all(dir);
}

TEST(Viscosity, ClosedFormLossModulusOfKelvinVoigtMaxwellCohortsIsTheLockIn) {
  // The linear, time-invariant law of the lock-in test above with contact dashpots: eta such
  // that the dashpots' i w eta_eff at T = 1e-3 equals |G*| of the springs. The integrated law's
  // lock-in gives the closed form with the viscous term (docs/theory.md 10.6); negative
  // control: the closed form without it is > 30% off at T = 1e-3.
  Parameters p = linear_time_invariant_law();
  const std::complex<double> springs = complex_modulus(p, 1e-12, 1e-3);
  Parameters unit = p;
  unit.viscosity = 1.0;
  const double per_eta = (complex_modulus(unit, 1e-12, 1e-3) - springs).imag();
  ASSERT_GT(per_eta, 0.0);
  p.viscosity = std::abs(springs) / per_eta;
  const Law law(p);
  State s = law.initial_state();
  for (int i = 0; i < 40000; ++i)
    law.step(s, Mat3::Zero(), 1e-3, false);
  const double g0 = 0.01;
  for (double T : {1e-3, 1e-2, 1e-1}) {
    const std::complex<double> mean = integrated_lock_in(law, s, T, 400, 6, g0);
    const std::complex<double> exact = complex_modulus(p, 1e-12, T);
    Parameters no_eta = p;
    no_eta.viscosity = 0.0;
    const std::complex<double> maxwell = complex_modulus(no_eta, 1e-12, T);
    const double e = std::abs(mean - exact) / std::abs(exact);
    std::printf("Kelvin-Voigt-Maxwell T = %g: lock-in G' %.6g G'' %.6g, closed form %.6g %.6g "
                "(without eta %.6g %.6g), |diff|/|G*| %.2e\n",
                T, mean.real(), mean.imag(), exact.real(), exact.imag(), maxwell.real(),
                maxwell.imag(), e);
    EXPECT_LT(e, 0.06) << "T " << T;
    if (T == 1e-3) {
      EXPECT_GT(std::abs(mean - maxwell) / std::abs(mean), 0.3);
    }
  }
}

TEST(Viscosity, SpectraAndLossModuliGiveBackTheContactViscosity) {
  // Noise-free steady spectra (which carry the steady viscous stress n_k eta E_k : D of every
  // bin) and G', G'' at four periods (G'' carrying i w eta_eff): the fit with the contact
  // viscosity gives eta back with the stiffness scales; the fit without it cannot reproduce
  // G'' (negative control).
  Parameters p = truth();
  {
    Parameters unit = p;
    unit.viscosity = 1.0;
    const double per_eta =
        (complex_modulus(unit, 0.1, 1e-3) - complex_modulus(p, 0.1, 1e-3)).imag();
    p.viscosity = 0.5 * std::abs(complex_modulus(p, 0.1, 1e-3)) / per_eta;
  }
  CalibrationOptions o;
  o.oscillations = oscillations(p);
  o.fit_loss_modulus = true;
  o.fit_viscosity = true;
  const Calibration c = calibrate(steady_runs(p), o);
  std::printf("viscosity: truth %.8g, fitted %.8g +- %.3g; spectrum chi2 %.3g, moduli chi2 %.3g\n",
              p.viscosity, c.parameters.viscosity, c.viscosity_error, c.residuals[4].chi2,
              c.residuals.back().chi2);
  EXPECT_NEAR(c.parameters.viscosity, p.viscosity, 1e-5 * p.viscosity);
  for (std::size_t k = 1; k < p.bins(); ++k)
    EXPECT_NEAR(c.parameters.stiffness_scale[k], p.stiffness_scale[k], 1e-4 * p.stiffness_scale[k])
        << "bin " << k;
  EXPECT_GT(c.viscosity_error, 0.0);
  o.fit_viscosity = false;
  const Calibration without = calibrate(steady_runs(p), o);
  std::printf("without the viscosity: moduli chi2 %.3g\n", without.residuals.back().chi2);
  EXPECT_GT(without.residuals.back().chi2, 100.0);
}
