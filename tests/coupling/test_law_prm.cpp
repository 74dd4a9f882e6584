// law.prm: defaults, round trip, one-line errors; the material-point driver and `point`.
#include "common/error.hpp"
#include "common/hdf5.hpp"
#include "common/stress.hpp"
#include "coupling/law_prm.hpp"
#include "coupling/point.hpp"
#include "law_fixtures.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <unistd.h>

using namespace enduring;
using namespace enduring::law;
using namespace enduring::law::testing;

namespace {

Parameters parse(const std::string& text) {
  params::Registry r;
  declare(r);
  r.parse_string(text, "law.prm");
  return read(r);
}

std::string error_of(const std::string& text) {
  try {
    parse(text);
  } catch (const InputError& e) {
    return e.what();
  }
  return "no error";
}

std::filesystem::path scratch_dir() {
  return std::filesystem::temp_directory_path() /
         ("enduring_test_coupling_" + std::to_string(::getpid()));
}
std::filesystem::path scratch(const std::string& name) {
  std::filesystem::create_directories(scratch_dir());
  return scratch_dir() / name;
}
// Removes the scratch directory once every test of the program has run.
struct ScratchCleanup : ::testing::Environment {
  void TearDown() override {
    std::error_code ec;
    std::filesystem::remove_all(scratch_dir(), ec);
  }
};
[[maybe_unused]] ::testing::Environment* const cleanup =
    ::testing::AddGlobalTestEnvironment(new ScratchCleanup);

} // namespace

TEST(LawPrm, DefaultsAreTheExampleLaw) {
  EXPECT_TRUE(parse("") == Parameters::example());
  params::Registry r;
  declare(r);
  std::ostringstream doc;
  r.print_defaults(doc);
  EXPECT_NE(doc.str().find("Eq. 23"), std::string::npos);
}

TEST(LawPrm, RoundTripKeepsEveryParameter) {
  Parameters p = full_law(ObjectiveRate::green_naghdi);
  p.onset_stress(0, 2) = p.onset_stress(2, 0) = 1e-3;
  p.tension_clamp = false;
  p.max_cohorts = 80;
  p.formation_exponent = 0.7;
  const Parameters back = parse(to_prm(p));
  EXPECT_TRUE(back == p);
  EXPECT_TRUE(parse(to_prm(Parameters::example())) == Parameters::example());
  // The unloading closure's keys: c_S and the collisional pressure rates (defaults: c_S = c_s
  // written as "c_s", no pressure rates).
  EXPECT_NE(to_prm(p).find("Long-age stress Weissenberg number = c_s"), std::string::npos);
  p.c_S = 0.37;
  p.pressure_rate.assign(p.bins(), 0.0);
  p.pressure_rate[2] = 12.5;
  const Parameters closure = parse(to_prm(p));
  EXPECT_TRUE(closure == p);
  EXPECT_EQ(closure.c_S_value(), 0.37);
  // The contact viscosity (docs/theory.md 3.3a): written, read back; a file without the key
  // (written before it existed) reads 0.
  p.viscosity = 2.5e-3;
  EXPECT_TRUE(parse(to_prm(p)) == p);
  std::string old = to_prm(p);
  const std::size_t at = old.find("  set Contact viscosity");
  ASSERT_NE(at, std::string::npos);
  old.erase(at, old.find('\n', at) - at + 1);
  EXPECT_EQ(parse(old).viscosity, 0.0);
  // The quasi-static formation rate (3.4) likewise.
  p.formation_quasistatic_rate = 0.0125;
  EXPECT_TRUE(parse(to_prm(p)) == p);
  std::string older = to_prm(p);
  const std::size_t q = older.find("  set Quasi-static rate");
  ASSERT_NE(q, std::string::npos);
  older.erase(q, older.find('\n', q) - q + 1);
  EXPECT_EQ(parse(older).formation_quasistatic_rate, 0.0);
  // The short rates' slopes (3.2): written, read back (negative ones too); without the keys (a
  // file written before them) or empty, none.
  p.population_rate_slope = {0.0, 12.5, -3.0, 1.0, 0.5, 0.25, 0.125};
  p.stress_rate_slope = {1.0, 2.0, 3.0, 4.0, 5.0, 6.0, -7.0};
  p.slope_limit_rate = 0.2;
  EXPECT_TRUE(parse(to_prm(p)) == p);
  std::string oldest = to_prm(p);
  for (const char* key :
       {"  set Population rate slopes", "  set Stress rate slopes", "  set Slope limit rate"}) {
    const std::size_t k = oldest.find(key);
    ASSERT_NE(k, std::string::npos) << key;
    oldest.erase(k, oldest.find('\n', k) - k + 1);
  }
  EXPECT_TRUE(parse(oldest).population_rate_slope.empty());
  EXPECT_TRUE(parse(oldest).stress_rate_slope.empty());
  EXPECT_EQ(parse(oldest).slope_limit_rate, 0.0);
  EXPECT_TRUE(parse(to_prm(Parameters::example())).stress_rate_slope.empty());
  // The rate-dependent stiffness (3.3b): the fast node's scales and the two node rates, read
  // back exactly; a file without the keys (written before them) is rate-independent.
  p.stiffness_scale_fast.assign(p.bins(), 0.0);
  p.stiffness_scale_fast[3] = 7.25;
  p.stiffness_rate_slow = 0.0125;
  p.stiffness_rate_fast = 0.2;
  EXPECT_TRUE(parse(to_prm(p)) == p);
  std::string before = to_prm(p);
  for (const char* key : {"  set Stiffness scales fast", "  set Stiffness node rates"}) {
    const std::size_t k = before.find(key);
    ASSERT_NE(k, std::string::npos) << key;
    before.erase(k, before.find('\n', k) - k + 1);
  }
  EXPECT_FALSE(parse(before).rate_dependent_stiffness());
  EXPECT_FALSE(parse(to_prm(Parameters::example())).rate_dependent_stiffness());
  // The strain-age stiffness (3.3c): its reference rate, read back exactly; a file without the
  // key (written before it) indexes the stiffness by age.
  Parameters strain = p;
  strain.stiffness_scale_fast.clear();
  strain.stiffness_rate_slow = strain.stiffness_rate_fast = 0.0;
  strain.stiffness_strain_rate = 0.0625;
  EXPECT_TRUE(parse(to_prm(strain)) == strain);
  // The unloading per strain (3.3d), read back exactly; without the key, none.
  strain.unloading_per_strain.assign(strain.bins(), 0.0);
  strain.unloading_per_strain[4] = 12.5;
  EXPECT_TRUE(parse(to_prm(strain)) == strain);
  {
    std::string older = to_prm(strain);
    const std::size_t uk = older.find("  set Unloading per strain");
    ASSERT_NE(uk, std::string::npos);
    older.erase(uk, older.find('\n', uk) - uk + 1);
    EXPECT_FALSE(parse(older).strain_unloading());
  }
  strain.unloading_per_strain.clear();
  std::string unkeyed = to_prm(strain);
  const std::size_t sk = unkeyed.find("  set Stiffness strain rate");
  ASSERT_NE(sk, std::string::npos);
  unkeyed.erase(sk, unkeyed.find('\n', sk) - sk + 1);
  EXPECT_FALSE(parse(unkeyed).strain_age_stiffness());
}

TEST(LawPrm, BadEntriesGiveOneLineInputErrors) {
  const std::string range =
      error_of("subsection Breakage\n set Long-age Weissenberg number = -1\nend\n");
  EXPECT_NE(range.find("Long-age Weissenberg number"), std::string::npos) << range;
  EXPECT_EQ(range.find('\n'), std::string::npos);
  const std::string count = error_of("subsection Breakage\n set Population rates = 1, 2\nend\n");
  EXPECT_NE(count.find("'Breakage/Population rates'"), std::string::npos) << count;
  EXPECT_NE(count.find("7 short bins"), std::string::npos) << count;
  const std::string cl =
      error_of("subsection Breakage\n set Perturbation force coefficient = 1\nend\n");
  EXPECT_NE(cl.find("Perturbation force coefficient"), std::string::npos) << cl;
  const std::string onset =
      error_of("subsection Formation\n set Onset stress = 1,0,0,0,0,0\nend\n");
  EXPECT_NE(onset.find("compressive"), std::string::npos) << onset;
  const std::string fabric = error_of("subsection Loading\n set Stiffness model = fabric\n"
                                      " set Fabric nn = 0.5, 0.5, 0.5, 0, 0, 0\n"
                                      " set Fabric nnnn = 1,1,1,0,0,0,0,0,0,0,0,0,0,0,0\nend\n");
  EXPECT_NE(fabric.find("Fabric"), std::string::npos) << fabric;
  EXPECT_NE(
      error_of("subsection Integration\n set Objective rate = oldroyd\nend\n").find("jaumann"),
      std::string::npos);
  EXPECT_NE(
      error_of("subsection Age partition\n set Long age bins = 16\nend\n").find("Long age bins"),
      std::string::npos);
  for (const char* v : {"0", "-1", "cs", "1e999"}) {
    const std::string cS = error_of(std::string("subsection Breakage\n set Long-age stress "
                                                "Weissenberg number = ") +
                                    v + "\nend\n");
    EXPECT_NE(cS.find("'Breakage/Long-age stress Weissenberg number'"), std::string::npos) << cS;
    EXPECT_EQ(cS.find('\n'), std::string::npos);
  }
  // Fast stiffness scales without node rates, node rates out of order, a wrong count.
  const std::string scales = "subsection Loading\n set Stiffness scales fast = "
                             "1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1\n";
  for (const std::string& bad :
       {scales + "end\n", scales + " set Stiffness node rates = 0.2, 0.1\nend\n",
        std::string("subsection Loading\n set Stiffness scales fast = 1, 2\n set Stiffness node "
                    "rates = 0.1, 0.2\nend\n")}) {
    const std::string e = error_of(bad);
    EXPECT_NE(e.find("'Loading/Stiffness"), std::string::npos) << e;
    EXPECT_EQ(e.find('\n'), std::string::npos) << e;
  }
  // Unloading per strain without a strain-age stiffness.
  {
    const std::string e = error_of(
        "subsection Breakage\n set Unloading per strain = 1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1\nend\n");
    EXPECT_NE(e.find("Unloading per strain"), std::string::npos) << e;
    EXPECT_EQ(e.find('\n'), std::string::npos) << e;
  }
  // A negative strain reference rate, and one together with fast scales.
  for (const std::string& bad :
       {std::string("subsection Loading\n set Stiffness strain rate = -0.1\nend\n"),
        scales + " set Stiffness node rates = 0.1, 0.2\n set Stiffness strain rate = 0.1\nend\n"}) {
    const std::string e = error_of(bad);
    EXPECT_NE(e.find("Stiffness strain rate"), std::string::npos) << e;
    EXPECT_EQ(e.find('\n'), std::string::npos) << e;
  }
  const std::string q =
      error_of("subsection Loading\n set Collisional pressure rates = 1, 2\nend\n");
  EXPECT_NE(q.find("Collisional pressure rates"), std::string::npos) << q;
  EXPECT_NE(q.find("16 bins"), std::string::npos) << q;
  for (const char* v : {"-1", "x"}) {
    const std::string qs =
        error_of(std::string("subsection Formation\n set Quasi-static rate = ") + v + "\nend\n");
    EXPECT_NE(qs.find("Quasi-static rate"), std::string::npos) << qs;
    EXPECT_EQ(qs.find('\n'), std::string::npos) << qs;
  }
  const std::string slopes = error_of("subsection Breakage\n set Stress rate slopes = 1, 2\nend\n");
  EXPECT_NE(slopes.find("'Breakage/Stress rate slopes'"), std::string::npos) << slopes;
  EXPECT_NE(slopes.find("7 short bins"), std::string::npos) << slopes;
  EXPECT_EQ(slopes.find('\n'), std::string::npos) << slopes;
  for (const char* v : {"-1", "x"}) {
    const std::string eta =
        error_of(std::string("subsection Loading\n set Contact viscosity = ") + v + "\nend\n");
    EXPECT_NE(eta.find("Contact viscosity"), std::string::npos) << eta;
    EXPECT_EQ(eta.find('\n'), std::string::npos) << eta;
  }
}

TEST(Point, SteadyShearThenStopKeepsTheLongAgeStress) {
  // Eq. 23 at rest: long-age contacts hardly relax (Fig. 8); only short ages drop (Fig. 9).
  const Parameters p = Parameters::example();
  const Schedule s = Schedule::parse("steady(rate=0.1, duration=60); stop(duration=20)");
  const auto out = run_point(p, s, 0.01);
  ASSERT_EQ(out.size(), 8001u);
  EXPECT_DOUBLE_EQ(out.back().time, 80.0);
  const Mat3 at_stop = out[6000].contact, later = out.back().contact;
  EXPECT_GT(at_stop(0, 2), 0.0);
  EXPECT_GT(pressure_of(at_stop), 0.0); // compressive
  EXPECT_GT(later(0, 2) / at_stop(0, 2), 0.5);
  EXPECT_LT(later(0, 2) / at_stop(0, 2), 1.0);
  EXPECT_THROW(run_point(p, Schedule::parse("stop(duration=1)", DrivenQuantity::torque), 0.1),
               InputError);
}

TEST(Point, PerturbedRestApproachesTheSpectrumPowerLaw) {
  // Eq. 28 holds for the whole spectrum only once t - t_s is long against the ages at the stop:
  // the local log-slope of |sigma_xz| tends to -c_l.
  Parameters p = Parameters::example();
  p.shear_rate_min = 0.0;
  p.c_p = 0.3;
  p.c_f = 0.1;
  const Schedule s = Schedule::parse("steady(rate=0.1, duration=60); perturb(amplitude=1, "
                                     "kick_rate=1, duration=20000)");
  const auto out = run_point(p, s, 1.0);
  const std::size_t a = out.size() - 1001, b = out.size() - 1;
  const double slope = std::log(out[b].contact(0, 2) / out[a].contact(0, 2)) /
                       std::log((out[b].time - 60.0) / (out[a].time - 60.0));
  EXPECT_NEAR(slope, -p.c_l(), 0.01 * p.c_l());
}

TEST(Point, MainWritesTheStressSeriesAndRejectsBadInput) {
  const auto law = scratch("law.prm"), schedule = scratch("schedule.prm"),
             output = scratch("point.h5");
  std::ofstream(law) << to_prm(Parameters::example());
  std::ofstream(schedule) << "subsection Schedule\n set Segments = steady(rate=0.1, duration=2); "
                             "stop(duration=1)\nend\nset Time step = 0.01\n";
  ASSERT_EQ(point_main({law.string(), schedule.string(), "-o", output.string()}), 0);
  const auto file = h5::File::open_read(output.string());
  const auto series = read_stress_series(file);
  EXPECT_EQ(series.size(), 301u);
  EXPECT_GT(series.back().contact(0, 2), 0.0);
  const auto bad = scratch("bad.prm");
  std::ofstream(bad) << "subsection Breakage\n set Minimum shear rate = -1\nend\n";
  EXPECT_EQ(point_main({bad.string(), schedule.string(), "-o", output.string()}), 2);
  EXPECT_EQ(point_main({law.string()}), 2);
}
