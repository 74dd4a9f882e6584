// Units: the paper's time unit and the SI mapping, both ways.
#include "common/units.hpp"

#include <gtest/gtest.h>

using namespace enduring::units;

TEST(Units, PaperTimeUnitIs0_9935) {
  // 100 periods of pi sqrt(2 m R / K_n) with m = R = 1, K_n = 2e5 (paper Sec. III).
  EXPECT_NEAR(paper_time_unit(), 0.99346, 1e-5);
  EXPECT_NEAR(oscillator_period(1, 1, 2e5), 9.9346e-3, 1e-7);
}

TEST(Units, SIStressUnitIsAbout6_9Pa) {
  const SIScale s; // R = 50 um, rho = 2650 kg/m^3, time unit 2 ms
  // m = rho 4/3 pi R^3 = 1.3875e-9 kg; stress unit m / (R t^2).
  EXPECT_NEAR(s.mass_kg(), 1.38753e-9, 1e-13);
  EXPECT_NEAR(s.unit(Quantity::stress), 6.9377, 1e-3);
  // gamma_dot = 0.1 per time unit is 50 per second.
  EXPECT_NEAR(s.to_si(Quantity::rate, 0.1), 50.0, 1e-12);
  EXPECT_NEAR(s.unit(Quantity::force), s.mass_kg() * s.radius_m / (s.time_unit_s * s.time_unit_s),
              1e-25);
  EXPECT_NEAR(s.unit(Quantity::torque), s.unit(Quantity::force) * s.radius_m, 1e-30);
}

TEST(Units, RoundTripEveryQuantity) {
  const SIScale s{1e-3, 1000.0, 0.5};
  for (const char* name : {"length", "time", "mass", "velocity", "rate", "acceleration", "force",
                           "stress", "energy", "torque", "density", "number_density"}) {
    const Quantity q = quantity_from_string(name);
    EXPECT_EQ(to_string(q), name);
    const double v = 0.123456789;
    EXPECT_NEAR(s.from_si(q, s.to_si(q, v)), v, 1e-15 * v) << name;
  }
  // Density of a particle in code units is 1 / (4/3 pi) and maps to rho_s.
  EXPECT_NEAR(s.to_si(Quantity::density, 1.0 / (4.0 / 3.0 * pi)), 1000.0, 1e-9);
}
