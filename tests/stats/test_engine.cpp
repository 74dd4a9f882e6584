// The accumulators inside a real run: a small sheared FCC box of the DEM engine.
#include "dem/prepare.hpp"
#include "dem/simulation.hpp"
#include "dem/stats/age_statistics.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <iostream>

namespace enduring::dem::stats {
namespace {

const Dataset& find(const std::vector<Dataset>& ds, const std::string& name) {
  for (const Dataset& d : ds)
    if (d.name == name)
      return d;
  throw std::runtime_error("no dataset " + name);
}

TEST(EngineRun, SpectrumSumsToTheEngineContactStressAndExposureToContactTime) {
  // 500 spheres (5^3 FCC cells) at theta_p = 0.6, gamma_dot = 0.1, random velocities to start
  // collisions; the window [0.5, 1.5] sampled every 0.25.
  Config cfg;
  Segment seg;
  seg.kind = SegmentKind::steady;
  seg.rate = 0.1;
  seg.duration = 1.0e6;
  cfg.shear = Schedule({seg});
  System sys = fcc_lattice(5, 0.6);
  assign_random_velocities(sys, 0.5, 3);
  Simulation sim(cfg, std::move(sys));
  sim.advance_to(0.5);

  AgeStatisticsSettings s;
  s.window_start = 0.5;
  s.window_end = 1.5;
  s.interval = 0.25;
  s.blocks = 4;
  AgeStatistics acc(s);
  acc.initialise(sim);

  Mat3 stress_sum = Mat3::Zero();
  std::size_t samples = 0, contacts_t0 = 0, contacts_t1 = 0;
  double contact_time = 0.0; // sum over steps in [t0, t1) of contacts x dt
  bool open = false;
  while (true) {
    const bool sampling = acc.due(sim.time());
    acc.evaluate(sim);
    const Observables o = sim.observables();
    if (sampling) {
      stress_sum += o.stress.contact;
      ++samples;
      if (!open)
        contacts_t0 = o.contacts;
      open = true;
    }
    if (acc.finished()) {
      contacts_t1 = o.contacts;
      break;
    }
    if (open)
      contact_time += double(o.contacts) * cfg.dt;
    sim.step();
  }
  const auto res = acc.results();
  EXPECT_EQ(samples, 5u);

  // The age spectrum sums to the engine's contact stress (the virial of the force loop).
  const Mat3 engine = stress_sum / double(samples);
  const Dataset& S = find(res, "spectrum/S");
  Mat3 sum = Mat3::Zero();
  for (std::size_t k = 0; k < S.value.size() / 9; ++k)
    for (int i = 0; i < 9; ++i)
      sum(i / 3, i % 3) += S.value[9 * k + i];
  std::cout << "engine contact stress xz " << engine(0, 2) << ", spectrum sum " << sum(0, 2)
            << ", contacts " << contacts_t0 << " -> " << contacts_t1 << ", breaks "
            << find(res, "counts/breaks").value[0] << "\n";
  ASSERT_GT(engine.norm(), 0.0);
  EXPECT_LT((sum - engine).norm(), 1e-12 * engine.norm());

  // Events and samples agree: formations - breaks in (t0, t1] = change of the contact number.
  EXPECT_EQ(find(res, "counts/formed").value[0] - find(res, "counts/breaks").value[0],
            double(contacts_t1) - double(contacts_t0));
  EXPECT_GT(find(res, "counts/breaks").value[0], 100.0);
  // 1/tau_S(a) needs every break's last stress (the broken_with_state hook); without it, NaN.
  const bool with_state =
      find(res, "counts/breaks_with_state").value[0] == find(res, "counts/breaks").value[0];
  const Dataset& itp = find(res, "spectrum/inverse_tau_S_pressure");
  EXPECT_EQ(std::isfinite(itp.value[0]), with_state);
  // The exact exposure adds up to the contact-time of the window.
  const Dataset& e = find(res, "spectrum/exposure");
  double exposure = 0.0;
  for (double v : e.value)
    exposure += v;
  EXPECT_NEAR(exposure, contact_time, 1e-9 * contact_time);
}

} // namespace
} // namespace enduring::dem::stats
