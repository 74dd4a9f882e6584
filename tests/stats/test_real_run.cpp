// Issue #4's checks on real runs (ctest -L slow): an ensemble of two sheared replicas with more
// than 1e5 breaks in its window must satisfy the integrated Eq. 11 within its errors, its
// direction maps (Eq. 9) must integrate to one over the sphere, and, as a negative control that
// the comparison can fail, the short-age (< 0.05) spectra of the linear and the Hertz model
// (Eq. 8 with p = 1 and 3/2) must differ significantly.
//
// usage: test_stats_real ENDURING "MPIEXEC" SOURCE_DIR   (the runs go to a fresh temp directory)
#include "dem/stats/age_statistics.hpp"
#include "dem/stats/direction_grid.hpp"

#include "common/hdf5.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <map>
#include <string>
#include <unistd.h>

namespace fs = std::filesystem;

namespace enduring::dem::stats {
namespace {

std::string enduring_binary, mpiexec, source_dir;

const Dataset& find(const std::vector<Dataset>& ds, const std::string& name) {
  for (const Dataset& d : ds)
    if (d.name == name)
      return d;
  throw std::runtime_error("no dataset " + name);
}

class RealRun : public ::testing::Test {
protected:
  struct Run {
    std::vector<Dataset> results;
    double dt = 0.0;
  };
  static std::map<std::string, Run>& runs() {
    static std::map<std::string, Run> r;
    return r;
  }
  static void SetUpTestSuite() {
    const fs::path work =
        fs::temp_directory_path() / ("enduring_real_run_" + std::to_string(getpid()));
    fs::create_directories(work);
    for (const std::string model : {"linear", "hertz"}) {
      const fs::path out = work / (model + ".h5");
      const std::string cmd = mpiexec + " -n 2 " + enduring_binary + " dem " + source_dir +
                              "/real_" + model + ".prm -o " + out.string() + " --quiet > " +
                              (work / (model + ".log")).string() + " 2>&1";
      if (std::system(cmd.c_str()) != 0)
        throw std::runtime_error("failed: " + cmd);
      const h5::File f = h5::File::open_read(out.string());
      const AgeStatistics acc = AgeStatistics::read(f);
      runs()[model] = {acc.results(), acc.settings().age_resolution};
    }
    fs::remove_all(work);
  }
};

/// chi^2 per bin and the largest pull of `difference` over bins where `measured` >= floor and
/// the bin is at least `width` wide (narrower bins share their spread counts).
struct Chi2 {
  double per_bin = 0.0, max_pull = 0.0;
  std::size_t bins = 0;
};
Chi2 chi2(const std::vector<Dataset>& r, const std::string& tag, double floor, double width) {
  const Dataset& d = find(r, "eq11_" + tag + "/difference");
  const Dataset& m = find(r, "eq11_" + tag + "/measured");
  const Dataset& e = find(r, "pg_" + tag + "/edges");
  Chi2 c;
  double sum = 0.0;
  for (std::size_t i = 0; i < d.value.size(); ++i) {
    if (!(d.error[i] > 0.0) || m.value[i] < floor || e.value[i + 1] - e.value[i] < width)
      continue;
    const double pull = d.value[i] / d.error[i];
    sum += pull * pull;
    c.max_pull = std::max(c.max_pull, std::abs(pull));
    ++c.bins;
  }
  c.per_bin = sum / double(c.bins);
  return c;
}

TEST_F(RealRun, MoreThan1e5BreaksAndTheIntegratedEq11Holds) {
  const Run& run = runs().at("linear");
  const double breaks = find(run.results, "counts/breaks").value[0];
  std::cout << "linear ensemble: " << breaks << " breaks in the window, dt " << run.dt << "\n";
  EXPECT_GE(breaks, 1e5);
  // P_g(a) <L> = 1 - F_L(a) (Eq. 11 integrated) bin by bin. The errors are jackknife errors
  // over 10 blocks (and 2 replicas): chi^2 per bin below 2 and no pull beyond 4 (neighbouring
  // bins share contacts, so chi^2 scatters more than for independent bins).
  for (const std::string tag : {"linear", "log"}) {
    const Chi2 c = chi2(run.results, tag, 1e-3, tag == "log" ? run.dt : 0.0);
    std::cout << "Eq. 11 on the " << tag << " binning: chi^2 per bin " << c.per_bin << " over "
              << c.bins << " bins, largest pull " << c.max_pull << "\n";
    EXPECT_GE(c.bins, 15u);
    EXPECT_LT(c.per_bin, 2.0);
    EXPECT_LT(c.max_pull, 4.0);
  }
  // P_g(0) = 1/<L> (Eq. 11 at a = 0).
  const Dataset& pg0 = find(run.results, "eq11/pg0");
  const Dataset& pred = find(run.results, "eq11/pg0_predicted");
  const double pull = (pg0.value[0] - pred.value[0]) / std::hypot(pg0.error[0], pred.error[0]);
  std::cout << "P_g(0) " << pg0.value[0] << " +- " << pg0.error[0] << ", 1/<L> " << pred.value[0]
            << " +- " << pred.error[0] << "\n";
  EXPECT_LT(std::abs(pull), 4.0);
}

TEST_F(RealRun, DirectionMapsIntegrateToOneOverTheSphere) {
  for (const auto& [model, run] : runs()) {
    const Dataset& d = find(run.results, "directions/density");
    const Dataset& n = find(run.results, "directions/contacts");
    std::size_t groups = 0;
    for (std::size_t g = 0; g < n.value.size(); ++g) {
      if (n.value[g] == 0.0)
        continue;
      double sum = 0.0;
      for (std::size_t c = 0; c < DirectionGrid::cells; ++c)
        sum += d.value[g * DirectionGrid::cells + c] *
               DirectionGrid::solid_angle(c / DirectionGrid::columns);
      EXPECT_NEAR(sum, 1.0, 1e-12) << model << " group " << g;
      ++groups;
    }
    EXPECT_EQ(groups, n.value.size()) << model << ": every default age group holds contacts";
  }
}

TEST_F(RealRun, NegativeControlShortAgeSpectraOfTheTwoModelsDiffer) {
  // P_g(a) below a = 0.05 on the log binning, bins at least one (Hertz) time step wide: the
  // linear plateau ends near its collision time 5e-3, Hertz's near 2.7e-2. The same chi^2 that
  // Eq. 11 passes must here be far beyond chance: p < 1e-6 needs chi^2 > 61.6 for 16 degrees of
  // freedom, 3.85 per bin, so at least 4 per bin (the jackknife errors are if anything too large:
  // Eq. 11's chi^2 per bin is below 1). Measured: 6.8 over 16 bins.
  const Run &lin = runs().at("linear"), &hz = runs().at("hertz");
  const Dataset& a = find(lin.results, "pg_log/density");
  const Dataset& b = find(hz.results, "pg_log/density");
  const Dataset& e = find(lin.results, "pg_log/edges");
  const double width = std::max(lin.dt, hz.dt);
  double sum = 0.0;
  std::size_t bins = 0;
  for (std::size_t i = 0; i < a.value.size(); ++i) {
    if (e.value[i + 1] > 0.05 || e.value[i + 1] - e.value[i] < width)
      continue;
    const double err = std::hypot(a.error[i], b.error[i]);
    if (!(err > 0.0))
      continue;
    sum += std::pow((a.value[i] - b.value[i]) / err, 2);
    ++bins;
  }
  std::cout << "short-age P_g, linear against Hertz: chi^2 per bin " << sum / double(bins)
            << " over " << bins << " bins\n";
  ASSERT_GE(bins, 5u);
  EXPECT_GE(bins, 15u);
  EXPECT_GT(sum / double(bins), 4.0);
}

} // namespace
} // namespace enduring::dem::stats

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  if (argc != 4) {
    std::cerr << "usage: test_stats_real ENDURING \"MPIEXEC\" SOURCE_DIR\n";
    return 2;
  }
  enduring::dem::stats::enduring_binary = argv[1];
  enduring::dem::stats::mpiexec = argv[2];
  enduring::dem::stats::source_dir = argv[3];
  return RUN_ALL_TESTS();
}
