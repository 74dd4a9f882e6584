// HDF5 round trip of every dataset, merging replicas, and `enduring spectra`.
#include "synthetic.hpp"

#include "common/error.hpp"
#include "dem/stats/spectra_main.hpp"

#include <gtest/gtest.h>

#include <cstdio>
#include <sstream>

namespace enduring::dem::stats::test {
namespace {

constexpr double volume = 1000.0, rate = 0.1;
constexpr std::size_t particles = 500;

std::function<double(Rng&)> mixture() {
  return [](Rng& rng) {
    const double tau = std::uniform_real_distribution<double>()(rng) < 0.7 ? 0.005 : 2.0;
    return std::exponential_distribution<double>(1.0 / tau)(rng);
  };
}

AgeStatisticsSettings settings() {
  return window(20.0, 60.0, 0.25, 8);
}

/// Equal to round-off: NaN matches NaN, inf matches inf, otherwise within rel times the
/// largest magnitude in the array (sums of signed terms lose digits to cancellation).
void expect_close(const std::vector<double>& a, const std::vector<double>& b, double rel,
                  const std::string& what) {
  ASSERT_EQ(a.size(), b.size()) << what;
  double scale = 0.0;
  for (double v : a)
    if (std::isfinite(v))
      scale = std::max(scale, std::abs(v));
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (std::isnan(a[i]) || std::isnan(b[i]) || std::isinf(a[i]) || std::isinf(b[i])) {
      EXPECT_TRUE((std::isnan(a[i]) && std::isnan(b[i])) || a[i] == b[i])
          << what << " [" << i << "]: " << a[i] << " vs " << b[i];
      continue;
    }
    EXPECT_NEAR(a[i], b[i], rel * scale) << what << " [" << i << "]";
  }
}

std::string temp_path(const std::string& stem) {
  return ::testing::TempDir() + "enduring_stats_" + stem + ".h5";
}

TEST(AgeStatisticsFile, RoundTripOfEveryDataset) {
  AgeStatistics acc(settings());
  acc.initialise(volume, particles, rate);
  const Stream s(100.0, 0.0, 60.0, mixture(), isotropic, 21);
  feed(acc, {&s});
  const std::string path = temp_path("roundtrip");
  std::remove(path.c_str());
  {
    h5::File f = h5::File::create(path);
    acc.write(f);
    f.commit();
  }
  const h5::File f = h5::File::open_read(path);
  const AgeStatistics back = AgeStatistics::read(f);
  // Raw sums and state come back exactly.
  ASSERT_EQ(back.raw_blocks().size(), acc.raw_blocks().size());
  for (std::size_t b = 0; b < acc.raw_blocks().size(); ++b)
    expect_close(back.raw_blocks()[b], acc.raw_blocks()[b], 0.0, "raw block");
  EXPECT_EQ(back.volume(), acc.volume());
  EXPECT_EQ(back.particles(), acc.particles());
  EXPECT_EQ(back.shear_rate(), acc.shear_rate());
  EXPECT_EQ(back.window_begin(), acc.window_begin());
  EXPECT_EQ(back.window_end(), acc.window_end());
  EXPECT_EQ(back.sample_instants(), acc.sample_instants());
  EXPECT_TRUE(back.settings().partition == acc.settings().partition);
  // Every derived dataset: as written in the file, and as recomputed from what was read.
  const auto res = acc.results(), res_back = back.results();
  ASSERT_EQ(res.size(), res_back.size());
  const h5::Location g = f.open_group("age_statistics");
  for (std::size_t i = 0; i < res.size(); ++i) {
    const Dataset& d = res[i];
    EXPECT_EQ(res_back[i].name, d.name);
    expect_close(res_back[i].value, d.value, 0.0, d.name);
    expect_close(res_back[i].error, d.error, 0.0, d.name + "_error");
    h5::Shape shape;
    expect_close(g.read<double>(d.name, &shape), d.value, 0.0, d.name + " in file");
    EXPECT_EQ(shape, d.shape) << d.name;
    if (!d.error.empty())
      expect_close(g.read<double>(d.name + "_error"), d.error, 0.0, d.name + "_error in file");
  }
  // spectrum/n and spectrum/S form a common AgeTotals group on the stored partition.
  const AgeTotals totals = AgeTotals::read(g, "spectrum");
  EXPECT_EQ(totals.size(), AgePartition::read(g).size());
  const Dataset& tot = find(res, "spectrum/total_S");
  for (int i = 0; i < 9; ++i)
    EXPECT_NEAR(totals.total_S()(i / 3, i % 3), tot.value[i], 1e-12 * std::abs(tot.value[0]));
  std::remove(path.c_str());
}

TEST(AgeStatisticsFile, MergingTwoReplicasEqualsAccumulatingBothStreams) {
  const Stream a(100.0, 0.0, 60.0, mixture(), isotropic, 31);
  const Stream b(100.0, 0.0, 60.0, mixture(), isotropic, 32, a.contacts.size());
  AgeStatistics ra(settings()), rb(settings()), both(settings());
  ra.initialise(volume, particles, rate);
  rb.initialise(volume, particles, rate);
  both.initialise(2.0 * volume, 2 * particles, rate);
  feed(ra, {&a});
  feed(rb, {&b});
  feed(both, {&a, &b});
  ra.merge(rb);
  EXPECT_EQ(ra.replicas(), 2);
  EXPECT_EQ(ra.volume(), both.volume());
  EXPECT_EQ(ra.particles(), both.particles());
  // Raw sums field by field (each to round-off relative to its own largest entry).
  const std::string path = temp_path("merge");
  std::remove(path.c_str());
  {
    h5::File f = h5::File::create(path);
    ra.write(f, "merged");
    both.write(f, "single");
    f.commit();
  }
  const h5::File f = h5::File::open_read(path);
  for (const std::string& name : both.raw_fields())
    expect_close(f.read<double>("merged/raw/" + name), f.read<double>("single/raw/" + name), 1e-12,
                 name);
  std::remove(path.c_str());
  const auto rm = ra.results(), rb1 = both.results();
  for (std::size_t i = 0; i < rm.size(); ++i) {
    expect_close(rm[i].value, rb1[i].value, 1e-10, rm[i].name);
    expect_close(rm[i].error, rb1[i].error, 1e-8, rm[i].name + "_error");
  }
  // Replicas with other settings are refused.
  AgeStatistics other(window(20.0, 60.0, 0.5, 8));
  other.initialise(volume, particles, rate);
  feed(other, {&a});
  EXPECT_THROW(ra.merge(other), std::invalid_argument);
}

TEST(Spectra, SummaryCsvAndMissingDataset) {
  AgeStatistics acc(settings());
  acc.initialise(volume, particles, rate);
  const Stream s(100.0, 0.0, 60.0, mixture(), isotropic, 41);
  feed(acc, {&s});
  const std::string path = temp_path("spectra");
  std::remove(path.c_str());
  {
    h5::File f = h5::File::create(path);
    acc.write(f);
    // The run driver's /constants: the linear model of the paper (Eq. 8, p = 1).
    const h5::Location c = f.group("constants");
    c.attr("kn", 2.0e5);
    c.attr("exponent", 1.0);
    c.attr("damping", 20.04);
    // and its /series rates (Fig. 7), equal here: formation - breakage is exactly 0.
    std::vector<double> t, rates;
    for (int i = 0; i <= 60; ++i) {
      t.push_back(i);
      rates.push_back(i ? 0.4 + 0.01 * std::sin(i) : 0.0);
    }
    f.write("series/time", t);
    f.write("series/formation_rate", rates);
    f.write("series/breakage_rate", rates);
    f.commit();
  }
  std::ostringstream summary;
  EXPECT_EQ(spectra_main({path}, summary), 0);
  std::cout << summary.str();
  EXPECT_NE(summary.str().find("tau_g = "), std::string::npos);
  EXPECT_NE(summary.str().find("c_s = tau_g gamma_dot (Eq. 23)"), std::string::npos);
  EXPECT_NE(summary.str().find("older than 10"), std::string::npos); // 1/gamma_dot
  EXPECT_NE(summary.str().find("binary collision time 0.00497"), std::string::npos);
  EXPECT_NE(summary.str().find("from /series (Fig. 7, 40 rows): formation - breakage 0 +- 0, "
                               "correlation of their fluctuations 1 +- "),
            std::string::npos);
  // The paper's binary collision times (Sec. III): 5.0e-3 (p = 1) and about 2.3e-2 (Hertz, at
  // relative speed 2 R gamma_dot; the undamped estimate is 10% longer).
  EXPECT_NEAR(binary_collision_time(2.0e5, 1.0, 20.04, 0.1), 5.0e-3, 0.05e-3);
  EXPECT_NEAR(binary_collision_time(2.0e5, 1.5, 20.04, 0.1), 2.3e-2, 0.3e-2);
  // Every dataset carries its meaning.
  const h5::File f = h5::File::open_read(path);
  EXPECT_NE(f.open_group("age_statistics/spectrum").attr_string("breakage_rate").find("1/tau_g"),
            std::string::npos);

  std::ostringstream csv;
  EXPECT_EQ(spectra_main({path, "--csv", "spectrum/S"}, csv), 0);
  std::istringstream lines(csv.str());
  std::string header, first;
  std::getline(lines, header);
  std::getline(lines, first);
  EXPECT_EQ(header, "row,c0,c1,c2,c3,c4,c5,c6,c7,c8");
  EXPECT_EQ(first.substr(0, 2), "0,");
  std::ostringstream abs_csv;
  EXPECT_EQ(spectra_main({path, "--csv", "/age_statistics/tail/tau_g"}, abs_csv), 0);

  try {
    std::ostringstream sink;
    spectra_main({path, "--csv", "spectrum/nonexistent"}, sink);
    FAIL() << "a missing dataset must throw";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("age_statistics/spectrum/nonexistent"), std::string::npos);
  }
  std::ostringstream sink;
  EXPECT_THROW(spectra_main({path + ".missing"}, sink), InputError);
  EXPECT_THROW(spectra_main({path, "--bogus"}, sink), InputError);
  std::remove(path.c_str());
}

} // namespace
} // namespace enduring::dem::stats::test
