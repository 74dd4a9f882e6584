// The perturbed-rest datum (coupling/perturbed.hpp, docs/theory.md 10.8): c_p of Eq. 24 from
// breaks and exposure by age, on synthetic populations whose contacts break exactly at
// 1/tau = c_p/a (or, the negative control, at an age-independent rate), and c_l, c_f from a
// run file's stress series.
#include "common/error.hpp"
#include "common/hdf5.hpp"
#include "common/stress.hpp"
#include "coupling/perturbed.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <random>

namespace {

using namespace enduring;

// The age partition of the DEM's statistics (dem/stats defaults).
const std::vector<double> edges = {0, 0.001, 0.003, 0.01, 0.03, 0.1, 0.3, 1,       2,
                                   3, 4,     6,     8,    12,   16,  20,  INFINITY};

struct Counts {
  std::vector<double> breaks, exposure;
};

/// N contacts with ages at the stop from the steady exponential age density (mean tau_g) stay
/// at rest from t = 0; each breaks at t with survival S(t) drawn exactly: Eq. 24's
/// (a_s / (a_s + t))^c_p, or exp(-r t) for an age-independent rate r. Breaks by age at break
/// and the exact exposure by age are counted over the window (t_b, t_end], as dem/stats does.
Counts population(std::uint64_t seed, int n, double c_p, double r, double t_b, double t_end) {
  std::mt19937_64 g(seed);
  std::exponential_distribution<double> age(1.0 / 2.5);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const std::size_t K = edges.size() - 1;
  Counts c{std::vector<double>(K, 0.0), std::vector<double>(K, 0.0)};
  auto bin = [](double a) {
    std::size_t k = 0;
    while (k + 1 < edges.size() - 1 && a >= edges[k + 1])
      ++k;
    return k;
  };
  for (int i = 0; i < n; ++i) {
    const double a_s = age(g), x = 1.0 - u(g);
    const double t_break = c_p > 0.0 ? a_s * (std::pow(x, -1.0 / c_p) - 1.0) : -std::log(x) / r;
    const double s = t_b, e = std::min(t_end, t_break);
    if (e > s) { // exposure of the ages a_s + [s, e], bin by bin
      double a = a_s + s;
      const double a_end = a_s + e;
      while (a < a_end) {
        const std::size_t k = bin(a);
        const double next = std::min(a_end, edges[k + 1]);
        c.exposure[k] += next - a;
        a = next;
      }
    }
    if (t_break > t_b && t_break <= t_end)
      c.breaks[bin(a_s + t_break)] += 1.0;
  }
  return c;
}

TEST(PerturbedRest, CpOfEq24IsRecoveredWithHonestIntervals) {
  // 100 data sets of 20000 contacts, c_p = 0.2, kicks over (0.5, 10] as case 10's quick tier.
  const double c_p = 0.2;
  int covered = 0;
  double mean = 0.0, mean_exponent = 0.0, error = 0.0, exponent_error = 0.0;
  const int sets = 100;
  for (int s = 0; s < sets; ++s) {
    const Counts c = population(1000 + std::uint64_t(s), 20000, c_p, 0.0, 0.5, 10.0);
    const law::HazardFit f = law::fit_hazard(edges, c.breaks, c.exposure, 1.0);
    covered += std::abs(f.c_p - c_p) <= 1.96 * f.c_p_error;
    mean += f.c_p / sets;
    mean_exponent += f.exponent / sets;
    error += f.c_p_error / sets;
    exponent_error += f.exponent_error / sets;
    if (s == 0) {
      EXPECT_EQ(f.bins.size(), 8u); // [1,2) ... [16,20): the open last bin is left out
      EXPECT_GT(f.total_breaks, 1000.0);
      // Eq. 24's model fits; the age-independent one does not.
      EXPECT_LT(f.chi2_c_p / f.dof_c_p, 3.0);
      EXPECT_GT(f.chi2_constant / f.dof_constant, 10.0);
      EXPECT_NEAR(f.exponent, 1.0, 3.0 * f.exponent_error);
    }
  }
  // Coverage of the 95% interval: binomial 100 trials, 88-99 is the band for such
  // tests.
  EXPECT_GE(covered, 88);
  EXPECT_LE(covered, 99);
  // The estimators' bias (the exposure's density inside a bin is interpolated, a_eff): measured
  // -0.13% in c_p and +0.003 in alpha, 0.09 and 0.15 of one data set's error (with an even
  // density, the logarithmic mean, it was -0.5% and -0.031: 0.4 and 1.5 errors). Below half
  // the error it moves the coverage of a 95% interval by at most ~3 points.
  EXPECT_LT(std::abs(mean - c_p), 0.5 * error);
  EXPECT_LT(std::abs(mean_exponent - 1.0), 0.5 * exponent_error);
}

TEST(PerturbedRest, AnAgeIndependentRateIsNotMistakenForEq24) {
  // Negative control: breaks at a constant 0.05 per unit time, whatever the age.
  const Counts c = population(7, 20000, 0.0, 0.05, 0.5, 10.0);
  const law::HazardFit f = law::fit_hazard(edges, c.breaks, c.exposure, 1.0);
  EXPECT_NEAR(f.exponent, 0.0, 3.0 * f.exponent_error);
  EXPECT_GT(std::abs(f.exponent - 1.0), 5.0 * f.exponent_error);
  EXPECT_GT(f.chi2_c_p / f.dof_c_p, 10.0);
  EXPECT_LT(f.chi2_constant / f.dof_constant, 3.0);
  EXPECT_NEAR(f.constant_rate, 0.05, 3.0 * 0.05 / std::sqrt(f.total_breaks));
}

TEST(PerturbedRest, RunFileGivesCpClAndCf) {
  const auto dir = std::filesystem::temp_directory_path() / "enduring_test_perturbed";
  std::filesystem::create_directories(dir);
  const std::string path = (dir / "run.h5").string();
  const double c_p = 0.2, c_l = 0.07, t_s = 1.0, t_b = 1.5, t_end = 11.0;
  const Counts c = population(3, 20000, c_p, 0.0, 0.5, 10.0);
  auto write = [&](const std::string& file, const std::string& schedule) {
    h5::File f = h5::File::create(file);
    f.group("constants").attr("schedule", schedule);
    const h5::Location g = f.group("age_statistics");
    g.group("age_partition").write("edges", edges);
    g.group("spectrum").write("breaks", c.breaks);
    g.open_group("spectrum").write("exposure", c.exposure);
    std::vector<StressSample> s;
    for (double t = 0.0; t <= t_end + 1e-9; t += 0.01) {
      StressSample q;
      q.time = t;
      // Eq. 28 after t_b; anything before it (the fit must ignore it).
      const double v = t < t_b ? 500.0 : 120.0 * std::pow((t - t_s) / (t_b - t_s), -c_l);
      q.contact(0, 2) = q.contact(2, 0) = v;
      s.push_back(q);
    }
    write_stress_series(f, s, "nondimensional");
    f.commit();
  };
  write(path, "steady(rate=0.1, duration=1); stop(duration=0.5); "
              "perturb(amplitude=0.3, kick_rate=1, duration=9.5)");
  const law::PerturbedRest r = law::read_perturbed_rest(path, 1.0);
  EXPECT_DOUBLE_EQ(r.t_s, t_s);
  EXPECT_DOUBLE_EQ(r.t_b, t_b);
  EXPECT_NEAR(r.t_end, t_end, 1e-12);
  EXPECT_NEAR(r.c_l, c_l, 1e-10);
  EXPECT_NEAR(r.hazard.c_p, c_p, 3.0 * r.hazard.c_p_error);
  EXPECT_DOUBLE_EQ(r.c_f, r.hazard.c_p - r.c_l);
  const std::string line = law::perturbed_rest_summary(r, path);
  EXPECT_NE(line.find("c_f = c_p - c_l"), std::string::npos);

  // Refusals: a file without the age statistics, and a schedule without a stop then kicks.
  const std::string bare = (dir / "bare.h5").string();
  {
    h5::File f = h5::File::create(bare);
    f.group("constants")
        .attr("schedule", "stop(duration=0.5); perturb(amplitude=0.3, "
                          "kick_rate=1, duration=9.5)");
    f.commit();
  }
  try {
    law::read_perturbed_rest(bare, 1.0);
    FAIL() << "a run file without /age_statistics was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("/age_statistics/spectrum/breaks"), std::string::npos)
        << e.what();
  }
  const std::string steady = (dir / "steady.h5").string();
  write(steady, "steady(rate=0.1, duration=11)");
  EXPECT_THROW(law::read_perturbed_rest(steady, 1.0), InputError);
  // Too young a window: no closed bin beyond age 30 has two bins with breaks.
  EXPECT_THROW(law::fit_hazard(edges, c.breaks, c.exposure, 30.0), InputError);
  std::filesystem::remove_all(dir);
}

} // namespace
