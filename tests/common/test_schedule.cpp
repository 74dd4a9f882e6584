// Schedules: evaluation at segment boundaries, exact integrals, text round trip, bad input.
#include "common/error.hpp"
#include "common/schedule.hpp"
#include "common/units.hpp"

#include <gtest/gtest.h>

#include <cmath>

using namespace enduring;

TEST(Schedule, BoundariesBelongToTheNextSegment) {
  const Schedule s = Schedule::parse(
      "steady(rate=0.1, duration=300); stop(duration=5); ramp(from=0, to=0.2, duration=2)");
  EXPECT_DOUBLE_EQ(s.end_time(), 307.0);
  EXPECT_EQ(s.at(0.0).segment, 0u);
  EXPECT_DOUBLE_EQ(s.value(299.999), 0.1);
  // t = 300 is the start of the stop.
  EXPECT_EQ(s.at(300.0).segment, 1u);
  EXPECT_EQ(s.at(300.0).kind, SegmentKind::stop);
  EXPECT_DOUBLE_EQ(s.value(300.0), 0.0);
  EXPECT_EQ(s.at(305.0).segment, 2u);
  EXPECT_DOUBLE_EQ(s.value(305.0), 0.0);
  EXPECT_DOUBLE_EQ(s.value(306.0), 0.1);
  // The end time belongs to the last segment.
  EXPECT_EQ(s.at(307.0).segment, 2u);
  EXPECT_NEAR(s.value(307.0), 0.2, 1e-15);
  EXPECT_THROW(s.at(307.1), std::out_of_range);
  EXPECT_THROW(s.at(-1e-9), std::out_of_range);
}

TEST(Schedule, OscillationDurationIsCyclesTimesPeriod) {
  const Schedule s = Schedule::parse("oscillate(amplitude=0.1, period=1e-3, cycles=10)");
  EXPECT_NEAR(s.end_time(), 1e-2, 1e-18);
  EXPECT_NEAR(s.value(0.25e-3), 0.1, 1e-14);  // sin(pi/2)
  EXPECT_NEAR(s.value(0.75e-3), -0.1, 1e-14); // sin(3 pi/2)
  // Over whole cycles the strain returns to zero; at a quarter period it is A T / (2 pi).
  EXPECT_NEAR(s.integral(1e-2), 0.0, 1e-16);
  EXPECT_NEAR(s.integral(0.5e-3), 0.1 * 1e-3 / units::pi, 1e-17);
}

TEST(Schedule, IntegralMatchesQuadrature) {
  const Schedule s = Schedule::parse("ramp(from=0.05, to=0.2, duration=3); "
                                     "oscillate(amplitude=0.3, period=0.7, phase=0.4, cycles=2.5); "
                                     "steady(rate=-0.1, duration=1); perturb(amplitude=1e-3, "
                                     "kick_rate=2, duration=4, rate=0.01)");
  // Composite Simpson with many points: exact integrals must agree to ~1e-12.
  const int n = 200000;
  const double T = s.end_time();
  double sum = 0.0;
  for (int i = 0; i <= n; ++i) {
    const double t = T * i / n;
    const double w = (i == 0 || i == n) ? 1 : (i % 2 ? 4 : 2);
    sum += w * s.value(t);
  }
  sum *= T / n / 3.0;
  // Simpson's error is dominated by the jumps between segments (value discontinuities).
  EXPECT_NEAR(s.integral(T), sum, 1e-4);
  EXPECT_NEAR(s.integral(3.0), 0.05 * 3 + 0.5 * 0.15 * 3, 1e-14);
  EXPECT_TRUE(s.at(T).perturbed);
  EXPECT_FALSE(s.at(1.0).perturbed);
}

TEST(Schedule, TextRoundTrip) {
  const Schedule a = Schedule::parse("steady(rate=0.1, duration=3); oscillate(amplitude=0.1, "
                                     "period=0.01, phase=0.5, cycles=3); stop(duration=1)");
  const Schedule b = Schedule::parse(a.to_string());
  ASSERT_EQ(a.segments().size(), b.segments().size());
  for (double t : {0.0, 1.0, 3.0, 3.004, 3.0299, 3.5})
    EXPECT_DOUBLE_EQ(a.value(t), b.value(t));
}

TEST(Schedule, BadSchedulesNameTheProblem) {
  auto message = [](const std::string& text) {
    try {
      Schedule::parse(text);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message("steady(rate=0.1)").find("duration"), std::string::npos);
  EXPECT_NE(message("oscillate(amplitude=0.1, period=-1, cycles=2)").find("must be > 0"),
            std::string::npos);
  EXPECT_NE(message("wobble(duration=1)").find("one of steady"), std::string::npos);
  EXPECT_NE(message("stop(duration=1, rate=3)").find("unknown argument"), std::string::npos);
  EXPECT_NE(message("steady(rate=abc, duration=1)").find("finite number"), std::string::npos);
  EXPECT_NE(message("").find("at least one segment"), std::string::npos);
  EXPECT_NE(message("stop(duration=1); steady(rate=1 duration=2)").find("segment 2"),
            std::string::npos);
}
