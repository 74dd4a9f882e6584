// Parameters: documented entries with ranges, one-line errors, resolved echo, schedules.
#include "common/error.hpp"
#include "common/params.hpp"

#include <gtest/gtest.h>

#include <sstream>

using namespace enduring;
using namespace enduring::params;

namespace {
void declare(Registry& r) {
  r.enter("Material");
  r.declare("Stiffness", "2e5", Patterns::Double(0.0), "Normal spring constant K_n.");
  r.declare("Model", "linear", Patterns::Selection("linear|hertz"), "Normal force law.");
  r.leave();
  r.declare("Particles", "4000", Patterns::Integer(2, 10000000), "Number of spheres.");
  declare_schedule(r, "steady(rate=0.1, duration=1)");
}
std::string error_of(const std::string& text) {
  Registry r;
  declare(r);
  try {
    r.parse_string(text, "case.prm");
  } catch (const InputError& e) {
    return e.what();
  }
  return "no error";
}
} // namespace

TEST(Params, GoodInputIsReadAndEchoed) {
  Registry r;
  declare(r);
  r.parse_string("# comment\nsubsection Material\n  set Stiffness = 1e4  # inline\n"
                 "  set Model = hertz\nend\nset Particles = 12\nsubsection Schedule\n"
                 "  set Segments = steady(rate=0.2, duration=3); \\\n stop(duration=1)\nend\n");
  EXPECT_DOUBLE_EQ(r.get_double("Material/Stiffness"), 1e4);
  EXPECT_EQ(r.get("Material/Model"), "hertz");
  EXPECT_EQ(r.get_integer("Particles"), 12);
  const Schedule s = read_schedule(r);
  EXPECT_DOUBLE_EQ(s.end_time(), 4.0);
  EXPECT_NE(r.resolved().find("hertz"), std::string::npos);
  std::ostringstream defaults;
  Registry fresh;
  declare(fresh);
  fresh.print_defaults(defaults);
  EXPECT_NE(defaults.str().find("Normal spring constant"), std::string::npos);
}

TEST(Params, BadEntriesGiveOneLineNamingKeyValueAndAllowed) {
  const std::string range = error_of("subsection Material\nset Stiffness = -3\nend\n");
  EXPECT_NE(range.find("'Material/Stiffness' = '-3'"), std::string::npos) << range;
  EXPECT_NE(range.find("allowed"), std::string::npos) << range;
  EXPECT_EQ(range.find('\n'), std::string::npos) << range;
  const std::string unknown = error_of("set Particels = 3\n");
  EXPECT_NE(unknown.find("'Particels'"), std::string::npos) << unknown;
  EXPECT_NE(unknown.find("Particles"), std::string::npos) << unknown; // lists what exists
  EXPECT_NE(error_of("subsection Materiel\nend\n").find("Material"), std::string::npos);
  EXPECT_NE(error_of("subsection Material\n").find("missing 'end'"), std::string::npos);
  EXPECT_NE(error_of("set Particles = 1\n").find("'1'"), std::string::npos);
  EXPECT_NE(error_of("subsection Material\nset Model = cubic\nend\n").find("linear"),
            std::string::npos);
  EXPECT_EQ(error_of("subsection Material\nset Model = hertz\nend\n"), "no error");
}

TEST(Params, NothingIsSetWhenAnyEntryIsBad) {
  Registry r;
  declare(r);
  EXPECT_THROW(r.parse_string("set Particles = 10\nset Particles = -1\n"), InputError);
  EXPECT_EQ(r.get_integer("Particles"), 4000);
}

TEST(Params, MissingFileIsAnInputError) {
  Registry r;
  declare(r);
  EXPECT_THROW(r.parse_file("/nonexistent/case.prm"), InputError);
}

TEST(Params, BadScheduleInAFileIsAnInputError) {
  Registry r;
  declare(r);
  r.parse_string("subsection Schedule\nset Segments = steady(rate=0.1)\nend\n");
  try {
    read_schedule(r);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("Schedule/Segments"), std::string::npos);
  }
}
