// case.prm with a size distribution (Particles/Radius distribution, Radius spread): the default
// time step and the dt <= t_c/10 check use the stiffest pair the distribution can give, and bad
// combinations are refused before any work.
#include "common/error.hpp"
#include "common/units.hpp"
#include "dem/contact_law.hpp"
#include "dem/run/run_parameters.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <utility>

namespace enduring::dem {
namespace {

RunSpec read(const std::string& text) {
  params::Registry r;
  declare_run_parameters(r);
  r.parse_string(text, "case.prm");
  return read_run_parameters(r);
}

std::string number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

/// The key of the InputError that reading `text` throws ("" if none).
std::string refused_key(const std::string& text) {
  try {
    read(text);
  } catch (const InputError& e) {
    return e.key().empty() ? e.what() : e.key();
  }
  return "";
}

const std::string random_uniform = "subsection Particles\n set Preparation = random\n"
                                   " set Radius distribution = uniform\n set Radius spread = 0.5\n";

// Linear contact, uniform radii in [0.5, 1.5], density 0 (m = r^3): the stiffest pair is two
// spheres of radius r = 0.5, m = 0.125: k = K_n/r, m_eff = m/2, so
// t_c = pi / sqrt(2 K_n/(r m) - (R_e/m)^2) and the default dt = t_c/50.
TEST(PolydisperseRun, DefaultTimeStepIsTheStiffestPairsClosedForm) {
  const RunSpec s = read(random_uniform + "end\n");
  const double kn = 2e5, re = 20.04, r = 0.5, m = 0.125;
  const double t_c = units::pi / std::sqrt(2.0 * kn / (r * m) - (re / m) * (re / m));
  EXPECT_NEAR(s.config.dt, t_c / 50.0, 1e-12 * t_c);
  const RunSpec mono = read("subsection Particles\n set Preparation = random\nend\n");
  const double t_c1 = units::pi / std::sqrt(2.0 * kn - re * re); // r = m = 1
  EXPECT_NEAR(mono.config.dt, t_c1 / 50.0, 1e-12 * t_c1);
}

// Hertz, lognormal sigma 0.2 (r_min = R e^{-0.6}), R = 2, density 3: m(r) = 3 (4/3) pi r^3,
// k = 1.5 K_n x^{1/2}/r at the expected overlap x = Delta/R_pair = 0.02.
TEST(PolydisperseRun, HertzTimeStepUsesTheSmallestSpheresAtTheExpectedOverlap) {
  const RunSpec s = read("subsection Particles\n set Preparation = random\n set Radius = 2\n"
                         " set Density = 3\n set Radius distribution = lognormal\n"
                         " set Radius spread = 0.2\nend\n"
                         "subsection Contact\n set Normal model = hertz\nend\n");
  const double kn = 2e5, re = 20.04;
  const double r = 2.0 * std::exp(-0.6);
  const double m = 3.0 * 4.0 / 3.0 * units::pi * r * r * r;
  const double k = 1.5 * kn * std::sqrt(0.02) / r;
  const double m_eff = 0.5 * m;
  const double t_c = units::pi / std::sqrt(k / m_eff - std::pow(re / (2.0 * m_eff), 2));
  EXPECT_NEAR(s.config.dt, t_c / 50.0, 1e-12 * t_c);
}

// The check: a dt allowed for equal spheres (just below t_c(R)/10) is refused once the
// distribution has smaller spheres, and just below t_c_min/10 is allowed.
TEST(PolydisperseRun, TimeStepCheckUsesTheStiffestPair) {
  const double kn = 2e5, re = 20.04;
  const double t_c1 = units::pi / std::sqrt(2.0 * kn - re * re);
  const std::string dt1 =
      "subsection Numerics\n set Time step = " + number(0.099 * t_c1) + "\nend\n";
  EXPECT_EQ(refused_key("subsection Particles\n set Preparation = random\nend\n" + dt1), "");
  EXPECT_EQ(refused_key(random_uniform + "end\n" + dt1), "Numerics/Time step");
  const double r = 0.5, m = 0.125;
  const double t_c = units::pi / std::sqrt(2.0 * kn / (r * m) - (re / m) * (re / m));
  EXPECT_EQ(refused_key(random_uniform + "end\nsubsection Numerics\n set Time step = " +
                        number(0.0999 * t_c) + "\nend\n"),
            "");
}

/// Brute force: the shortest damped collision time over a grid of pairs (a, b) of radii in
/// [r_min, r_max], with R_pair = 2ab/(a + b) and the reduced mass.
double brute_force_t_c(const ContactConfig& c, const RadiusDistribution& d, double mass, double x,
                       int n) {
  const double s = c.exponent == 1.0 ? c.kn : 1.5 * c.kn * std::sqrt(x);
  double best = INFINITY;
  for (int i = 0; i <= n; ++i)
    for (int j = 0; j <= n; ++j) {
      const double a = d.min() + (d.max() - d.min()) * i / n;
      const double b = d.min() + (d.max() - d.min()) * j / n;
      const double ma = mass * std::pow(a / d.radius, 3), mb = mass * std::pow(b / d.radius, 3);
      const double t =
          damped_collision_time(s * (a + b) / (2.0 * a * b), ma * mb / (ma + mb), c.damping);
      if (t > 0.0)
        best = std::min(best, t);
    }
  return best;
}

// The closed form is the minimum over all pairs, also where the dashpot matters: with a strong
// dashpot the fastest pair is two spheres of radius r* = R_e (3/(4 s rho))^{1/2} (k = s/r), not
// the smallest two; with the paper's constants it is the smallest two. For r_min = 0.4, rho = 1,
// r* lies inside [0.4, 1.6] with the smallest pair still underdamped when the damping ratio
// there, R_e/(2 s rho r_min^2)^{1/2}, is in (sqrt(2/3), 1): R_e in (207, 253) for the linear
// law (s = K_n), (95, 116) for Hertz (s = 1.5 K_n 0.02^{1/2}).
TEST(PolydisperseRun, StiffestPairIsTheMinimumOverAllPairs) {
  RadiusDistribution d;
  d.kind = RadiusDistribution::Kind::uniform;
  d.radius = 1.0;
  d.spread = 0.6; // radii in [0.4, 1.6]
  for (const auto& [exponent, damping] : {std::pair{1.0, 20.04}, std::pair{1.0, 230.0},
                                          std::pair{1.5, 20.04}, std::pair{1.5, 105.0}}) {
    ContactConfig c;
    c.kn = 2e5;
    c.exponent = exponent;
    c.damping = damping;
    const double t = stiffest_collision_time(c, d, 1.0, 0.02);
    const double brute = brute_force_t_c(c, d, 1.0, 0.02, 120);
    ASSERT_GT(t, 0.0);
    EXPECT_LE(t, brute * (1.0 + 1e-12)) << "damping " << damping << " p " << exponent;
    EXPECT_GE(t, brute * (1.0 - 1e-3)) << "damping " << damping << " p " << exponent;
  }
  // The paper's constants: exactly the two smallest spheres.
  ContactConfig c;
  const double r = 0.4, m = r * r * r;
  EXPECT_NEAR(stiffest_collision_time(c, d, 1.0, 0.02),
              damped_collision_time(c.kn / r, 0.5 * m, c.damping), 1e-15);
  // A contact of the smallest spheres that is overdamped: no collision time (as for equal
  // spheres).
  c.damping = 2.0 * std::sqrt(c.kn / r * 0.5 * m) * 1.01;
  EXPECT_EQ(stiffest_collision_time(c, d, 1.0, 0.02), 0.0);
}

// Equal spheres: the distribution form is exactly the two-sphere form (so the monodisperse
// default time step does not move).
TEST(PolydisperseRun, MonodisperseCollisionTimeIsUnchanged) {
  for (double exponent : {1.0, 1.5}) {
    ContactConfig c;
    c.exponent = exponent;
    for (auto kind : {RadiusDistribution::Kind::mono, RadiusDistribution::Kind::uniform}) {
      RadiusDistribution d;
      d.kind = kind;
      d.radius = 1.7;
      EXPECT_EQ(stiffest_collision_time(c, d, 2.3, 0.02),
                stiffest_collision_time(c, 1.7, 2.3, 0.02));
    }
  }
}

TEST(PolydisperseRun, BadSizeInputIsRefused) {
  // A lattice of equal spheres.
  EXPECT_EQ(refused_key("subsection Particles\n set Number = 256\n"
                        " set Radius distribution = uniform\n set Radius spread = 0.2\nend\n"),
            "Particles/Radius distribution");
  // A spread without a distribution.
  EXPECT_EQ(refused_key("subsection Particles\n set Radius spread = 0.2\nend\n"),
            "Particles/Radius spread");
  // Beyond the lognormal's range.
  EXPECT_EQ(refused_key("subsection Particles\n set Preparation = random\n"
                        " set Radius distribution = lognormal\n set Radius spread = 0.6\nend\n"),
            "Particles/Radius spread");
  // Beyond the key's range, and an unknown distribution (the pattern's one-line error).
  EXPECT_THROW(read("subsection Particles\n set Preparation = random\n"
                    " set Radius distribution = uniform\n set Radius spread = 0.95\nend\n"),
               InputError);
  EXPECT_THROW(read("subsection Particles\n set Radius distribution = gamma\nend\n"), InputError);
  // Random placement with a distribution still refuses fractions it cannot reach.
  EXPECT_EQ(refused_key(random_uniform + " set Volume fraction = 0.65\nend\n"),
            "Particles/Volume fraction");
  // Spread 0 is equal spheres: allowed with fcc.
  EXPECT_EQ(refused_key("subsection Particles\n set Number = 256\n"
                        " set Radius distribution = uniform\nend\n"),
            "");
}

} // namespace
} // namespace enduring::dem
