// The accumulators against synthetic contact streams with known laws: the long-age relaxation
// time (Eq. 6) and its interval, the breakage rate per age bin, the integrated Eq. 11, direction
// maps (Eq. 9) and the age-resolved stress (Eq. 12).
#include "synthetic.hpp"

#include "dem/stats/direction_grid.hpp"
#include "dem/stats/jackknife.hpp"

#include <gtest/gtest.h>

#include <iostream>
#include <random>

namespace enduring::dem::stats::test {
namespace {

constexpr double volume = 1000.0, rate = 0.1;
constexpr std::size_t particles = 500;

std::function<double(Rng&)> exponential_life(double tau) {
  return [tau](Rng& rng) { return std::exponential_distribution<double>(1.0 / tau)(rng); };
}

/// Binary collisions (short) and enduring contacts (long): weight w_short with tau_short.
std::function<double(Rng&)> mixture_life(double w_short, double tau_short, double tau_long) {
  return [=](Rng& rng) {
    const double tau =
        std::uniform_real_distribution<double>()(rng) < w_short ? tau_short : tau_long;
    return std::exponential_distribution<double>(1.0 / tau)(rng);
  };
}

/// One steady stream over [0, end] observed in [burn, end]: returns the finished accumulator.
AgeStatistics run(const std::function<double(Rng&)>& life, double lambda, double burn, double end,
                  double interval, int blocks, std::uint64_t seed) {
  AgeStatistics acc(window(burn, end, interval, blocks));
  acc.initialise(volume, particles, rate);
  const Stream s(lambda, 0.0, end, life, isotropic, seed);
  feed(acc, {&s});
  return acc;
}

TEST(SyntheticStreams, ExponentialLifeSpansGiveTauWithinItsInterval) {
  const double tau = 2.0;
  const AgeStatistics acc = run(exponential_life(tau), 50.0, 40.0, 440.0, 0.25, 20, 1);
  const TailFit f = acc.tail_fit(), h = acc.tail_fit_hazard();
  std::cout << "exponential: tau_g = " << f.tau << " +- " << f.error << " [" << f.lo << ", " << f.hi
            << "], hazard " << h.tau << " +- " << h.error << "\n";
  EXPECT_LT(f.lo, tau);
  EXPECT_GT(f.hi, tau);
  EXPECT_LT(h.lo, tau);
  EXPECT_GT(h.hi, tau);
  EXPECT_LT(f.error, 0.05 * tau);
  EXPECT_NEAR(f.c_s, f.tau * rate, 1e-14);

  // Memoryless life spans: 1/tau_g(a) = 1/tau in every bin (Eq. 6 with constant tau_g).
  const auto res = acc.results();
  const Dataset& r = find(res, "spectrum/breakage_rate");
  const Dataset& nb = find(res, "spectrum/breaks");
  for (std::size_t k = 0; k < r.value.size(); ++k)
    if (nb.value[k] >= 30) {
      EXPECT_NEAR(r.value[k], 1.0 / tau, 5.0 * r.error[k]) << "bin " << k;
    }
}

TEST(SyntheticStreams, MixtureGivesLongTauAndTheAgeDependentBreakageRate) {
  const double ws = 0.7, ts = 0.005, tl = 2.0;
  const AgeStatistics acc = run(mixture_life(ws, ts, tl), 100.0, 40.0, 440.0, 0.25, 20, 2);
  const TailFit f = acc.tail_fit();
  std::cout << "mixture: tau_g = " << f.tau << " +- " << f.error << " [" << f.lo << ", " << f.hi
            << "]\n";
  EXPECT_LT(f.lo, tl);
  EXPECT_GT(f.hi, tl);

  // Closed form per bin: breaks / exposure = (S(a_k) - S(a_k+1)) / int_bin S da, S the survival.
  const auto S = [&](double a) { return ws * std::exp(-a / ts) + (1 - ws) * std::exp(-a / tl); };
  const auto intS = [&](double a) {
    return std::isinf(a)
               ? ws * ts + (1 - ws) * tl
               : ws * ts * (1 - std::exp(-a / ts)) + (1 - ws) * tl * (1 - std::exp(-a / tl));
  };
  const auto res = acc.results();
  const Dataset& r = find(res, "spectrum/breakage_rate");
  const Dataset& nb = find(res, "spectrum/breaks");
  const AgePartition& p = acc.settings().partition;
  std::size_t checked = 0;
  for (std::size_t k = 0; k < p.size(); ++k) {
    if (nb.value[k] < 30)
      continue;
    const double hi = p.upper(k), lo = p.lower(k);
    const double expect = (S(lo) - (std::isinf(hi) ? 0.0 : S(hi))) / (intS(hi) - intS(lo));
    EXPECT_NEAR(r.value[k], expect, 5.0 * r.error[k]) << "bin " << k;
    ++checked;
  }
  EXPECT_GE(checked, 10u);
  // Short ages break at the binary rate, long ages at 1/tau_long.
  EXPECT_GT(r.value[0], 50.0);
  EXPECT_NEAR(r.value[p.bin_of(5.0)], 1.0 / tl, 0.1 / tl);
}

TEST(SyntheticStreams, NinetyFivePercentIntervalsCoverTheTruth) {
  const double tau = 2.0;
  const int streams = 100;
  for (const bool mixed : {false, true}) {
    int cover_g = 0, cover_h = 0;
    for (int s = 0; s < streams; ++s) {
      const AgeStatistics acc =
          mixed ? run(mixture_life(0.7, 0.005, tau), 50.0, 40.0, 240.0, 0.5, 10, 2000 + s)
                : run(exponential_life(tau), 20.0, 40.0, 240.0, 0.5, 10, 1000 + s);
      const TailFit f = acc.tail_fit(), h = acc.tail_fit_hazard();
      cover_g += f.lo < tau && tau < f.hi;
      cover_h += h.lo < tau && tau < h.hi;
    }
    std::cout << (mixed ? "mixture" : "exponential") << ": the 95% intervals cover tau in "
              << cover_g << " of " << streams << " streams (P_g tail fit), " << cover_h
              << " (tail hazard)\n";
    EXPECT_GE(cover_g, 88);
    EXPECT_LE(cover_g, 99);
    EXPECT_GE(cover_h, 88);
    EXPECT_LE(cover_h, 99);
  }
}

TEST(SyntheticStreams, StudentQuantiles) {
  // Tables: t_{0.975} for 1, 2, 3, 9, 30 degrees of freedom.
  EXPECT_NEAR(student_t_quantile(0.975, 1), 12.7062, 1e-4);
  EXPECT_NEAR(student_t_quantile(0.975, 2), 4.3027, 1e-4);
  EXPECT_NEAR(student_t_quantile(0.975, 3), 3.1824, 4e-3);
  EXPECT_NEAR(student_t_quantile(0.975, 9), 2.2622, 1e-4);
  EXPECT_NEAR(student_t_quantile(0.975, 30), 2.0423, 1e-4);
  EXPECT_NEAR(student_t_quantile(0.025, 9), -2.2622, 1e-4);
}

TEST(SyntheticStreams, IntegratedEq11HoldsInASteadyWindow) {
  const AgeStatistics acc = run(mixture_life(0.7, 0.005, 2.0), 100.0, 40.0, 440.0, 0.25, 20, 3);
  const auto res = acc.results();
  for (const std::string tag : {"linear", "log"}) {
    const Dataset& d = find(res, "eq11_" + tag + "/difference");
    const Dataset& m = find(res, "eq11_" + tag + "/measured");
    double chi2 = 0.0;
    std::size_t used = 0;
    for (std::size_t i = 0; i < d.value.size(); ++i) {
      if (!(d.error[i] > 0.0) || m.value[i] < 1e-3)
        continue;
      EXPECT_LT(std::abs(d.value[i]), 5.0 * d.error[i]) << tag << " bin " << i;
      chi2 += d.value[i] * d.value[i] / (d.error[i] * d.error[i]);
      ++used;
    }
    std::cout << "Eq. 11 " << tag << ": chi^2 " << chi2 << " over " << used << " bins\n";
    EXPECT_GE(used, 10u);
    EXPECT_LT(chi2 / double(used), 2.0);
  }
  // P_g(0) = 1/<L>, with <L> = 0.7 * 0.005 + 0.3 * 2.
  const Dataset& pg0 = find(res, "eq11/pg0");
  const Dataset& pred = find(res, "eq11/pg0_predicted");
  EXPECT_NEAR(pg0.value[0], pred.value[0], 4.0 * std::hypot(pg0.error[0], pred.error[0]));
  EXPECT_NEAR(pred.value[0], 1.0 / (0.7 * 0.005 + 0.3 * 2.0), 0.05 * pred.value[0]);
  // Formation and breakage balance in the steady state.
  const Dataset& diff = find(res, "rates/difference");
  EXPECT_LT(std::abs(diff.value[0]), 4.0 * diff.error[0]);
  EXPECT_NEAR(find(res, "rates/formation").value[0], 2.0 * 100.0 / particles, 0.05 * 0.4);
}

/// The integrated Eq. 11 on ages the engine records: birth and break times on a step grid dt
/// (a contact is seen first at the end of the step in which it formed, and is gone at the end
/// of the step in which it broke; one that forms and breaks within a step is never seen).
/// Returns chi^2 per bin of the log binning and the P_g(0) pull.
std::pair<double, double> eq11_on_a_step_grid(double dt, double resolution) {
  AgeStatisticsSettings set = window(40.0, 240.0, 0.25, 20);
  set.age_resolution = resolution;
  AgeStatistics acc(set);
  acc.initialise(volume, particles, rate);
  Stream st(100.0, 0.0, 240.0, mixture_life(0.7, 0.005, 2.0), isotropic, 11);
  std::vector<Contact> seen;
  for (Contact c : st.contacts) {
    c.birth = std::ceil(c.birth / dt) * dt;
    c.death = std::ceil(c.death / dt) * dt;
    if (c.death > c.birth)
      seen.push_back(c);
  }
  st.contacts = seen;
  feed(acc, {&st});
  const auto res = acc.results();
  const Dataset& d = find(res, "eq11_log/difference");
  const Dataset& m = find(res, "eq11_log/measured");
  double chi2 = 0.0;
  std::size_t used = 0;
  // Bins narrower than dt share their spread counts (fully correlated, one degree of freedom
  // between them, which the P_g(0) pull tests): chi^2 over the bins at least dt wide.
  const Dataset& edges = find(res, "pg_log/edges");
  for (std::size_t i = 0; i < d.value.size(); ++i)
    if (d.error[i] > 0.0 && m.value[i] >= 1e-3 && edges.value[i + 1] - edges.value[i] >= dt) {
      chi2 += d.value[i] * d.value[i] / (d.error[i] * d.error[i]);
      ++used;
    }
  const Dataset& pg0 = find(res, "eq11/pg0");
  const Dataset& pred = find(res, "eq11/pg0_predicted");
  const double pull = (pg0.value[0] - pred.value[0]) / std::hypot(pg0.error[0], pred.error[0]);
  return {chi2 / double(used), pull};
}

TEST(SyntheticStreams, IntegratedEq11HoldsOnTheEnginesStepGrid) {
  // dt = 1e-3 is ten times the first log bin's width (1e-4 .. 1.26e-4) and a fifth of the
  // short life: spreading each age over [a, a + dt) keeps every bin and P_g(0) consistent.
  const auto [chi2, pull] = eq11_on_a_step_grid(1e-3, 1e-3);
  std::cout << "Eq. 11 on a step grid dt = 1e-3: chi^2 per log bin " << chi2 << ", P_g(0) pull "
            << pull << "\n";
  // chi^2 per bin: neighbouring log bins share contacts, so it scatters more than 27
  // independent bins would (0.4 to 1.7 over seeds 11-14); 2 still catches a bias of 1 sigma
  // per bin, and P_g(0), where the rounding acts, has its own pull.
  EXPECT_LT(chi2, 2.0);
  EXPECT_LT(std::abs(pull), 4.0);
  // The control: the same stream binned at the recorded ages: P_g(0), counted below the first
  // log edge (1e-4 < dt), holds the contacts of recorded age 0 and, as t - birth rounds, some
  // of age dt; the check must see it.
  const auto [chi2_raw, pull_raw] = eq11_on_a_step_grid(1e-3, 0.0);
  std::cout << "  without the spreading: chi^2 per log bin " << chi2_raw << ", P_g(0) pull "
            << pull_raw << "\n";
  EXPECT_GT(std::abs(pull_raw), 5.0);
}

/// Samples of short-lived contacts with directions from `direction`, fresh at every sample.
AgeStatistics fresh_direction_samples(const std::function<Vec3(Rng&)>& direction,
                                      std::size_t per_sample, std::size_t samples) {
  AgeStatistics acc(window(0.0, double(samples - 1), 1.0, 10));
  acc.initialise(volume, particles, rate);
  Rng rng(7);
  std::uniform_real_distribution<double> age(0.0, 0.005);
  for (std::size_t k = 0; k < samples; ++k) {
    acc.begin_sample(double(k));
    for (std::size_t m = 0; m < per_sample; ++m) {
      Contact c{m, double(k) - age(rng), 0.0, direction(rng), Vec3::Zero(), 0.0};
      acc.sample(sample_of(c, double(k)));
    }
  }
  acc.finish();
  return acc;
}

TEST(DirectionMaps, IntegrateToOneOverTheSphere) {
  const AgeStatistics acc = fresh_direction_samples(isotropic, 50, 200);
  const auto res = acc.results();
  const Dataset& d = find(res, "directions/density");
  const Dataset& nc = find(res, "directions/contacts");
  for (std::size_t g = 0; g < nc.value.size(); ++g) {
    if (nc.value[g] == 0.0)
      continue; // the groups 2-3 and 4-inf hold none of these young contacts
    double sum = 0.0;
    for (std::size_t c = 0; c < DirectionGrid::cells; ++c)
      sum += d.value[g * DirectionGrid::cells + c] *
             DirectionGrid::solid_angle(c / DirectionGrid::columns);
    EXPECT_NEAR(sum, 1.0, 1e-12) << "group " << g;
  }
  EXPECT_EQ(nc.value[0], 50.0 * 200.0);
  EXPECT_EQ(nc.value[1], 50.0 * 200.0);
  EXPECT_EQ(nc.value[2], 0.0);
}

TEST(DirectionMaps, FastCellEqualsCell) {
  // fast_cell (the statistics' per-contact path, without acos and atan2) must give cell()'s index
  // for every direction: random unit vectors, and vectors on and within 1e-15 .. 1e-6 (in angle)
  // of every row and column edge, the poles and the axes, where the rounding inside cell()
  // decides.
  std::mt19937_64 rng(11);
  std::normal_distribution<double> g;
  std::size_t checked = 0, mismatches = 0, without_margin = 0;
  const auto check = [&](const Vec3& n) {
    ++checked;
    without_margin += DirectionGrid::fast_cell(n, 0.0) != DirectionGrid::cell(n);
    if (DirectionGrid::fast_cell(n) != DirectionGrid::cell(n) && ++mismatches <= 5)
      ADD_FAILURE() << "n = (" << n.x() << ", " << n.y() << ", " << n.z() << "): fast_cell "
                    << DirectionGrid::fast_cell(n) << ", cell " << DirectionGrid::cell(n);
  };
  for (int k = 0; k < 1000000; ++k)
    check(Vec3(g(rng), g(rng), g(rng)).normalized());
  const double offsets[] = {0.0,   1e-15,  -1e-15, 3e-13,   -3e-13, 1e-10, -1e-10,
                            9e-10, -9e-10, 1.1e-9, -1.1e-9, 1e-6,   -1e-6};
  std::size_t straddled = 0; // edges whose two sides (at +-1e-6) cell() puts in different cells
  for (std::size_t r = 0; r <= DirectionGrid::rows; ++r)
    for (std::size_t c = 0; c <= DirectionGrid::columns; ++c) {
      // Along a row edge (theta = r dtheta) at a column centre, and along a column edge.
      const auto at = [](double theta, double phi) {
        return Vec3(std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi),
                    std::cos(theta));
      };
      const double theta_e = double(r) * DirectionGrid::dtheta,
                   phi_e = double(c) * DirectionGrid::dphi;
      const double theta_c = DirectionGrid::theta_centre(std::min(r, DirectionGrid::rows - 1)),
                   phi_c = DirectionGrid::phi_centre(std::min(c, DirectionGrid::columns - 1));
      for (double o : offsets) {
        check(at(theta_e + o, phi_c));
        check(at(theta_c, phi_e + o));
        check(at(theta_e + o, phi_e + o));
      }
      if (r > 0 && r < DirectionGrid::rows && c < DirectionGrid::columns)
        straddled += DirectionGrid::cell(at(theta_e - 1e-6, phi_c)) !=
                     DirectionGrid::cell(at(theta_e + 1e-6, phi_c));
      if (c < DirectionGrid::columns && r < DirectionGrid::rows)
        straddled += DirectionGrid::cell(at(theta_c, phi_e - 1e-6)) !=
                     DirectionGrid::cell(at(theta_c, phi_e + 1e-6));
    }
  for (const Vec3& n :
       {Vec3(0, 0, 1), Vec3(0, 0, -1), Vec3(1, 0, 0), Vec3(-1, 0, 0), Vec3(0, 1, 0), Vec3(0, -1, 0),
        Vec3(1e-300, -1e-300, 1), Vec3(-1e-12, 1e-12, -1), Vec3(0, 0, 1.0000000000000002)})
    check(n);
  std::cout << checked << " directions, " << straddled << " edge crossings straddled\n";
  EXPECT_EQ(mismatches, 0u);
  // The edge inputs do sit on both sides of every edge (17 row edges x 36 columns, 36 column
  // edges x 18 rows), so a finder with a misplaced edge would fail above.
  EXPECT_EQ(straddled, 17u * 36u + 36u * 18u);
  // Negative control: without the margin (no fall-back to cell() near the edges) the same inputs
  // do find other cells, so the comparison can fail.
  std::cout << without_margin << " differ without the margin\n";
  EXPECT_GT(without_margin, 0u);
}

TEST(DirectionMaps, RecoverAKnownAnisotropicDistribution) {
  // Density (1/4 pi)(1 + beta (3 (n.e)^2 - 1)) about the compression axis theta = 3 pi/4, phi = 0.
  const double beta = 0.6;
  const Vec3 e(std::sin(0.75 * M_PI), 0.0, std::cos(0.75 * M_PI));
  const std::size_t per_sample = 100, samples = 2000;
  const AgeStatistics acc = fresh_direction_samples(anisotropic(e, beta), per_sample, samples);
  const auto res = acc.results();
  const Dataset& d = find(res, "directions/density");
  const double counted = 2.0 * double(per_sample * samples); // both particles
  double z2 = 0.0, zmax = 0.0;
  for (std::size_t r = 0; r < DirectionGrid::rows; ++r)
    for (std::size_t c = 0; c < DirectionGrid::columns; ++c) {
      // Cell average of the density by a 16 x 16 midpoint rule.
      double integral = 0.0;
      const int q = 16;
      for (int a = 0; a < q; ++a)
        for (int b = 0; b < q; ++b) {
          const double th = (double(r) + (a + 0.5) / q) * DirectionGrid::dtheta;
          const double ph = (double(c) + (b + 0.5) / q) * DirectionGrid::dphi;
          const Vec3 n(std::sin(th) * std::cos(ph), std::sin(th) * std::sin(ph), std::cos(th));
          const double cs = n.dot(e);
          integral += (1.0 + beta * (3 * cs * cs - 1)) / (4 * M_PI) * std::sin(th) *
                      (DirectionGrid::dtheta / q) * (DirectionGrid::dphi / q);
        }
      const double omega = DirectionGrid::solid_angle(r);
      const double measured = d.value[r * DirectionGrid::columns + c];
      const double count = measured * counted * omega;
      const double z = (measured - integral / omega) / (std::sqrt(count) / (counted * omega));
      z2 += z * z;
      zmax = std::max(zmax, std::abs(z));
    }
  const double mean_z2 = z2 / double(DirectionGrid::cells);
  std::cout << "anisotropic map: mean z^2 " << mean_z2 << ", max |z| " << zmax << "\n";
  EXPECT_GT(mean_z2, 0.75);
  EXPECT_LT(mean_z2, 1.25);
  EXPECT_LT(zmax, 5.0);

  // Fabric: <n n> = I/3 + (2 beta/5)(e e - I/3) in the youngest bins.
  const Dataset& f2 = find(res, "spectrum/fabric2");
  const Dataset& nk = find(res, "spectrum/n");
  const Mat3 expect =
      Mat3::Identity() / 3.0 + (2.0 * beta / 5.0) * (e * e.transpose() - Mat3::Identity() / 3.0);
  for (std::size_t k = 0; k < nk.value.size(); ++k) {
    if (nk.value[k] == 0.0)
      continue;
    for (int i = 0; i < 9; ++i)
      EXPECT_NEAR(f2.value[9 * k + i], expect(i / 3, i % 3), 5.0 * f2.error[9 * k + i] + 1e-3)
          << "bin " << k << " component " << i;
  }
}

TEST(StressSpectrum, BinsSumToTheDirectlySummedStress) {
  AgeStatistics acc(window(40.0, 140.0, 0.25, 10));
  acc.initialise(volume, particles, rate);
  const Stream s(100.0, 0.0, 140.0, mixture_life(0.7, 0.005, 2.0), isotropic, 11);
  const Fed fed = feed(acc, {&s});
  const auto res = acc.results();
  const Mat3 direct = fed.moment_sum / (volume * double(fed.samples));
  const Dataset& S = find(res, "spectrum/S");
  const Dataset& Ss = find(res, "spectrum/S_spring");
  const Dataset& Sd = find(res, "spectrum/S_dashpot");
  const Dataset& So = find(res, "spectrum/S_older");
  Mat3 sum = Mat3::Zero();
  for (std::size_t k = 0; k < S.value.size() / 9; ++k)
    for (int i = 0; i < 9; ++i) {
      sum(i / 3, i % 3) += S.value[9 * k + i];
      EXPECT_NEAR(Ss.value[9 * k + i] + Sd.value[9 * k + i], S.value[9 * k + i],
                  1e-12 * direct.norm());
    }
  const double tol = 1e-12 * direct.norm();
  for (int i = 0; i < 9; ++i) {
    EXPECT_NEAR(sum(i / 3, i % 3), direct(i / 3, i % 3), tol);
    EXPECT_NEAR(find(res, "spectrum/total_S").value[i], direct(i / 3, i % 3), tol);
    EXPECT_NEAR(So.value[i], direct(i / 3, i % 3), tol); // contacts older than 0: all of them
  }
  EXPECT_EQ(find(res, "counts/sampled").value[0], double(fed.sampled));
  // Older contacts carry more stress per contact (the force grows with age here): contacts
  // older than 1 (stress_ages[0]) carry a larger share of the pressure than of the contacts.
  const AgePartition& p = acc.settings().partition;
  const Dataset& frac = find(res, "spectrum/fraction");
  double older_share = 0.0;
  for (std::size_t k = p.bin_of(1.0); k < p.size(); ++k)
    older_share += frac.value[k];
  EXPECT_GT(find(res, "stress_older/fraction_pressure").value[0], older_share + 0.05);
  // The stress-weighted breakage rate of long-lived bins follows 1/tau_long.
  const Dataset& itp = find(res, "spectrum/inverse_tau_S_pressure");
  const std::size_t k5 = p.bin_of(5.0);
  EXPECT_NEAR(itp.value[k5], 0.5, 5.0 * itp.error[k5]);
}

} // namespace
} // namespace enduring::dem::stats::test
