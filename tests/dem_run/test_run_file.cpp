// The run file's formation and breakage rate series (docs/hdf5.md: 2 x events / (N dt_sample)
// over the interval since the previous sample, 0 in the first row) against the events a
// ContactObserver counts in the same run, interval by interval, with unequal sample intervals.
#include "common/hdf5.hpp"
#include "dem/prepare.hpp"
#include "dem/run/run_file.hpp"
#include "dem/simulation.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <string>
#include <unistd.h>
#include <vector>

namespace enduring::dem {
namespace {

struct Count : ContactObserver {
  std::uint64_t formed_events = 0, broken_events = 0;
  void formed(std::size_t, std::size_t, double, double) override { ++formed_events; }
  void broken(std::size_t, std::size_t, double, double) override { ++broken_events; }
};

TEST(RunFile, RateSeriesEqualCountedEvents) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() /
                                    ("enduring_test_run_file_" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  const std::string path = (dir / "rates.h5").string();
  h5::quiet_errors();

  // 256 spheres (FCC at theta_p = 0.6, no contacts at t = 0) with rms speed 1 under
  // gamma_dot = 1: tens of events per sample interval.
  Config cfg;
  Segment seg;
  seg.kind = SegmentKind::steady;
  seg.rate = 1.0;
  seg.duration = 1.0;
  cfg.shear = Schedule({seg});
  System s = fcc_lattice(4, 0.6);
  assign_random_velocities(s, 1.0, 5, 1.0);
  Simulation sim(cfg, s);
  ASSERT_EQ(sim.observables().formed, 0u);
  Count count;
  sim.add_observer(count);
  const double n = double(sim.system().size());

  std::vector<double> times = {0.0}, formed = {0.0}, broken = {0.0};
  {
    RunFileWriter writer(path, "resolved", sim);
    writer.sample(sim);
    // Unequal intervals (multiples of dt = 1e-4): the rate divides by each one.
    double t = 0.0;
    for (int k = 0; k < 24; ++k) {
      const double interval = (k % 3 == 0 ? 0.01 : k % 3 == 1 ? 0.025 : 0.0055);
      const std::uint64_t f0 = count.formed_events, b0 = count.broken_events;
      t += interval;
      sim.advance_to(t);
      writer.sample(sim);
      const double dt_sample = sim.time() - times.back();
      times.push_back(sim.time());
      formed.push_back(2.0 * double(count.formed_events - f0) / (n * dt_sample));
      broken.push_back(2.0 * double(count.broken_events - b0) / (n * dt_sample));
    }
    writer.commit();
  }
  // The engine's own totals agree with the observer's.
  EXPECT_EQ(sim.observables().formed, count.formed_events);
  EXPECT_EQ(sim.observables().broken, count.broken_events);
  EXPECT_GT(count.broken_events, 500u); // enough events for every interval to matter

  const h5::File f = h5::File::open_read(path);
  const std::vector<double> ft = f.read<double>("series/time");
  const std::vector<double> fr = f.read<double>("series/formation_rate");
  const std::vector<double> br = f.read<double>("series/breakage_rate");
  ASSERT_EQ(ft.size(), times.size());
  ASSERT_EQ(fr.size(), times.size());
  ASSERT_EQ(br.size(), times.size());
  EXPECT_EQ(fr[0], 0.0);
  EXPECT_EQ(br[0], 0.0);
  int nonzero = 0;
  for (std::size_t k = 0; k < times.size(); ++k) {
    EXPECT_EQ(ft[k], times[k]);
    // The same integers and interval: equal up to the rounding of the division (1e-13 is far
    // below the change of one event in an interval, 2 / (N dt_sample) / rate ~ 1e-2).
    EXPECT_NEAR(fr[k], formed[k], 1e-13 * std::abs(formed[k])) << "row " << k;
    EXPECT_NEAR(br[k], broken[k], 1e-13 * std::abs(broken[k])) << "row " << k;
    nonzero += fr[k] > 0 && br[k] > 0;
  }
  EXPECT_GE(nonzero, 20);
  std::printf("rates: %llu formed, %llu broken over %zu rows; last row %.4f %.4f\n",
              static_cast<unsigned long long>(count.formed_events),
              static_cast<unsigned long long>(count.broken_events), times.size(), fr.back(),
              br.back());
  std::filesystem::remove_all(dir);
}

} // namespace
} // namespace enduring::dem
