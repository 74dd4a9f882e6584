// `enduring validate`: runs the validation cases and writes build/report/ (issue #7).
// Cases whose modules are not built yet are reported as skipped, saying what is missing.
#include "validation/cli/commands.hpp"

#include "common/error.hpp"
#include "common/version.hpp"

#include <chrono>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <set>

namespace enduring::cli {

namespace {

struct CaseInfo {
  const char* name;
  const char* claim;
  const char* needs; ///< what must exist before it can run
};

const std::vector<CaseInfo>& cases() {
  static const std::vector<CaseInfo> list = {
      {"01_binary_collision", "binary collision time and restitution (Sec. III, Eq. 8)",
       "dem/ engine (#3)"},
      {"02_age_spectra", "steady-shear age spectra, Figs. 1-2", "dem/ age statistics (#4)"},
      {"03_direction_maps", "direction maps of four age groups, Figs. 3-6",
       "dem/ age statistics (#4)"},
      {"04_life_spans", "Eq. 11 between P_L and P_g", "dem/ age statistics (#4)"},
      {"05_formation_breakage", "formation equals breakage in steady state, Fig. 7",
       "dem/ age statistics (#4)"},
      {"06_relaxation_time", "tau_g gamma_dot = c_s across shear rates, Eq. 23",
       "dem/ age statistics (#4)"},
      {"07_shear_stop", "fast drop then plateau after a stop, Figs. 8-9", "dem/ engine (#3)"},
      {"08_oscillatory_shear", "oscillatory shear at T = 1e-3 and 1e-2, Figs. 10-11",
       "dem/ engine (#3)"},
      {"09_law_vs_dem", "calibrated law predicts stop and oscillation",
       "coupling/ law and fit (#5)"},
      {"10_slow_relaxation", "power-law vs logarithmic relaxation, Eqs. 24-30",
       "dem/ perturbations (#3)"},
      {"11_couette_cell", "Couette torque relaxation and loops", "fem/ Couette cell (#6)"},
      {"12_lammps_crosscheck", "effective friction, coordination and breakage vs LAMMPS",
       "dem/ engine (#3)"},
  };
  return list;
}

std::string json_escape(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '"' || c == '\\')
      o += '\\';
    o += c;
  }
  return o;
}

} // namespace

int run_validate(const Args& args) {
  std::string tier = "quick";
  std::set<std::string> only;
  bool estimate = false;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a == "--tier" && i + 1 < args.size()) {
      tier = args[++i];
      if (tier != "quick" && tier != "paper")
        throw InputError("--tier", tier, "one of quick, paper");
    } else if (a == "--cases") {
      while (i + 1 < args.size() && args[i + 1].rfind("--", 0) != 0)
        only.insert(args[++i]);
    } else if (a == "--jobs" && i + 1 < args.size()) {
      const std::string v = args[++i];
      if (v.empty() || v.find_first_not_of("0123456789") != std::string::npos || v == "0")
        throw InputError("--jobs", v, "a positive integer");
    } else if (a == "--estimate") {
      estimate = true;
    } else {
      throw InputError("argument", a,
                       "one of --tier quick|paper, --cases NAME..., --jobs N, --estimate");
    }
  }
  for (const auto& n : only) {
    bool known = false;
    for (const auto& c : cases())
      known = known || n == c.name;
    if (!known)
      throw InputError("--cases", n,
                       "a case name from validation/cases/ (e.g. 01_binary_collision)");
  }

  const auto start = std::chrono::steady_clock::now();
  const std::filesystem::path report = std::filesystem::path(ENDURING_BINARY_DIR) / "report";
  std::filesystem::create_directories(report);
  std::string json = "{\"tier\":\"" + tier + "\",\"git_sha\":\"" + git_sha() + "\",\"cases\":[";
  std::string rows;
  int ran = 0, skipped = 0;
  bool first = true;
  std::cout << "enduring validate: tier " << tier << "\n";
  for (const auto& c : cases()) {
    if (!only.empty() && !only.count(c.name))
      continue;
    // No case can run yet: every one needs a module that is not built.
    const std::string why = std::string("not built yet: needs ") + c.needs;
    if (estimate) {
      std::cout << "  " << c.name << ": cannot run yet (" << why << ")\n";
      continue;
    }
    std::cout << "  " << c.name << ": skipped (" << why << ")\n";
    ++skipped;
    json += std::string(first ? "" : ",") + "{\"name\":\"" + c.name +
            "\",\"status\":\"skipped\",\"seconds\":0,\"reason\":\"" + json_escape(why) +
            "\",\"criteria\":[]}";
    rows += std::string("<tr><td>") + c.name + "</td><td>" + c.claim + "</td><td>skipped</td><td>" +
            why + "</td></tr>\n";
    first = false;
  }
  json += "]}\n";
  if (estimate)
    return exit_ok;
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  {
    std::ofstream out(report / "results.json.part");
    out << json;
  }
  std::filesystem::rename(report / "results.json.part", report / "results.json");
  {
    std::ofstream out(report / "index.html.part");
    out << "<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>enduring validation "
           "report</title></head><body>\n<h1>enduring validation report</h1>\n<p>tier "
        << tier << ", enduring " << version() << " (git " << git_sha() << ")</p>\n"
        << "<table border=\"1\"><tr><th>case</th><th>claim</th><th>status</th><th>note</th></tr>\n"
        << rows << "</table>\n</body></html>\n";
  }
  std::filesystem::rename(report / "index.html.part", report / "index.html");
  std::cout << "enduring validate: " << ran << " cases ran, " << skipped
            << " skipped because their modules are not built yet (" << seconds << " s)\n"
            << "report: " << (report / "index.html").string() << "\n";
  return exit_ok;
}

} // namespace enduring::cli
