// The smoke version of the steady-shear validation cases (02, 03, 05) and its negative
// controls. Three tiny runs of the real program (256 spheres, gamma_dot = 0.1, 25 time units,
// statistics over t = 10..25) differ only in `Negative control`: none, the normal dashpot's
// sign flipped (Eq. 8 with -R_e: collisions gain energy), and the streaming difference
// gamma_dot dz e_x dropped from the contact relative velocity. The criteria
// (smoke_criteria.txt) are the paper's claims of cases 02, 03 and 05 with the same statistical
// tolerances as the full cases; correct physics must meet all of them and each wrong physics
// must fail at least one.
//
// usage: test_validation_smoke ENDURING SOURCE_DIR WORK_DIR
#include "validation/cases/drivers.hpp"
#include "validation/cases/support.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <future>
#include <map>

namespace fs = std::filesystem;
using namespace enduring::validation;

namespace {

std::string g_program, g_source, g_work;

struct Outcome {
  std::map<std::string, Measurement> values;
  std::vector<std::string> failed; ///< criteria not met
};

/// Runs one tiny steady shear with the given negative-control settings and judges it.
Outcome run_variant(const std::string& name, bool flip, bool drop) {
  const fs::path dir = fs::path(g_work) / name;
  fs::create_directories(dir);
  const fs::path prm = dir / "case.prm";
  std::ofstream(prm) << "subsection Particles\n  set Number = 256\n  set Volume fraction = 0.6\n"
                        "  set Seed = 3\nend\n"
                        "subsection Schedule\n  set Segments = steady(rate=0.1, duration=25)\nend\n"
                        "subsection Age statistics\n  set Window start = 10\n  set Blocks = 5\n"
                        "end\nsubsection Output\n  set VTU = false\nend\n"
                        "subsection Negative control\n  set Flip dashpot sign = "
                     << (flip ? "true" : "false")
                     << "\n  set Drop streaming term = " << (drop ? "true" : "false") << "\nend\n";
  const std::string out = (dir / "run.h5").string();
  fs::remove(out);
  run_enduring({"dem", prm.string(), "-o", out, "--quiet"}, 1, (dir / "dem.log").string());
  Outcome o;
  o.values["tail_exponential_z"] = tail_exponential_z(out);
  o.values["stagnation_minus_compression_z"] = stagnation_minus_compression_z(out);
  o.values["rate_difference"] = rate_difference(out);
  const Measurement d = dashpot_shear_stress(out);
  o.values["dashpot_shear_stress"] = d;
  o.values["dashpot_shear_stress_z"] = {d.value / d.error, 0.0};
  for (const auto& c : read_criteria(fs::path(g_source) / "smoke_criteria.txt")) {
    const auto it = o.values.find(c.name);
    if (it == o.values.end() || !meets(c, it->second))
      o.failed.push_back(c.name);
  }
  std::ofstream log(dir / "values.txt");
  for (const auto& [k, m] : o.values)
    log << k << ' ' << m.value << " +- " << m.error << '\n';
  for (const auto& f : o.failed)
    log << "failed " << f << '\n';
  return o;
}

class Smoke : public ::testing::Test {
protected:
  static void SetUpTestSuite() {
    set_enduring_program(g_program);
    // Three single-threaded runs, two at a time on a 2-core machine.
    auto a = std::async(std::launch::async, run_variant, "correct", false, false);
    auto b = std::async(std::launch::async, run_variant, "flip_dashpot", true, false);
    runs()["correct"] = a.get();
    runs()["drop_streaming"] = run_variant("drop_streaming", false, true);
    runs()["flip_dashpot"] = b.get();
  }
  static std::map<std::string, Outcome>& runs() {
    static std::map<std::string, Outcome> r;
    return r;
  }
  static std::string describe(const Outcome& o) {
    std::string s;
    for (const auto& [k, m] : o.values)
      s += "  " + k + " = " + std::to_string(m.value) + " +- " + std::to_string(m.error) + "\n";
    for (const auto& f : o.failed)
      s += "  failed: " + f + "\n";
    return s;
  }
};

TEST_F(Smoke, CorrectPhysicsMeetsEveryCriterion) {
  const Outcome& o = runs()["correct"];
  EXPECT_TRUE(o.failed.empty()) << describe(o);
}

TEST_F(Smoke, FlippedDashpotFails) {
  // Anti-damped collisions heat the packing into a gas: no long-lived contacts remain, so the
  // exponential long-age tail of case 02 (Fig. 2) does not exist.
  const Outcome& o = runs()["flip_dashpot"];
  EXPECT_FALSE(o.failed.empty()) << describe(o);
}

TEST_F(Smoke, DroppedStreamingTermFails) {
  // Without the mean shear in the relative velocity the contacts no longer see the flow: the
  // direction maps of case 03 (Fig. 3) lose their stagnation-point maxima.
  const Outcome& o = runs()["drop_streaming"];
  EXPECT_FALSE(o.failed.empty()) << describe(o);
}

} // namespace

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  if (argc != 4) {
    std::fprintf(stderr, "usage: %s ENDURING SOURCE_DIR WORK_DIR\n", argv[0]);
    return 2;
  }
  g_program = argv[1];
  g_source = argv[2];
  g_work = argv[3];
  return RUN_ALL_TESTS();
}
