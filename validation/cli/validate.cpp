// `enduring validate` and `enduring report` (issue #7): run the cases, compare with their
// criteria, write build/report/results.json and the self-contained build/report/index.html.
// Results are reused when a case's inputs, the code version (git SHA, clean tree) and the
// tier are unchanged.
#include "validation/case.hpp"
#include "validation/cli/commands.hpp"

#include "common/error.hpp"
#include "common/version.hpp"

#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <future>
#include <iomanip>
#include <iostream>
#include <set>
#include <sstream>
#include <unistd.h>

namespace enduring::cli {

namespace fs = std::filesystem;
using namespace enduring::validation;

namespace {

const fs::path source_dir = ENDURING_SOURCE_DIR;
const fs::path binary_dir = ENDURING_BINARY_DIR;

std::string json_string(const std::string& s) {
  std::string o = "\"";
  for (char c : s) {
    switch (c) {
    case '"':
      o += "\\\"";
      break;
    case '\\':
      o += "\\\\";
      break;
    case '\n':
      o += "\\n";
      break;
    case '\t':
      o += "\\t";
      break;
    default:
      if (static_cast<unsigned char>(c) < 0x20)
        continue;
      o += c;
    }
  }
  return o + "\"";
}

std::string json_number(double v) {
  if (!std::isfinite(v))
    return "null";
  std::ostringstream o;
  o << std::setprecision(10) << v;
  return o.str();
}

std::string read_text(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

/// Writes atomically: NAME.part, then rename.
void write_text(const fs::path& p, const std::string& text) {
  const fs::path part = p.string() + ".part";
  {
    std::ofstream out(part, std::ios::binary);
    out << text;
    if (!out)
      throw std::runtime_error("cannot write " + part.string());
  }
  fs::rename(part, p);
}

/// FNV-1a over the case folder's files (names and contents), the tier and the code version.
std::string cache_key(const fs::path& case_dir, Tier tier) {
  std::uint64_t h = 1469598103934665603ull;
  auto mix = [&](const std::string& s) {
    for (unsigned char c : s) {
      h ^= c;
      h *= 1099511628211ull;
    }
  };
  std::vector<fs::path> files;
  if (fs::exists(case_dir))
    for (const auto& e : fs::recursive_directory_iterator(case_dir))
      if (e.is_regular_file())
        files.push_back(e.path());
  std::sort(files.begin(), files.end());
  for (const auto& f : files) {
    mix(fs::relative(f, case_dir).string());
    mix(read_text(f));
  }
  mix(to_string(tier));
  mix(git_sha());
  std::ostringstream o;
  o << std::hex << h << "-" << git_sha();
  return o.str();
}

bool passes(const Criterion& c, const Measurement& m) {
  switch (c.kind[0]) {
  case 'a':
    return std::abs(m.value - c.target) <= c.tolerance;
  case 'r':
    return std::abs(m.value - c.target) <= c.tolerance * std::abs(c.target);
  case 'm':
    return c.kind == "max" ? m.value <= c.target : m.value >= c.target;
  case 's':
    return m.error > 0 && std::abs(m.value - c.target) <= c.tolerance * m.error;
  }
  return false;
}

struct Outcome {
  std::string json; ///< the case's object in results.json
  std::string status;
  double seconds = 0;
  bool reused = false;
};

Outcome run_case(const CaseSpec& spec, Tier tier) {
  Outcome o;
  const fs::path case_dir = source_dir / "validation" / "cases" / spec.name;
  const fs::path work_dir = binary_dir / "validation" / spec.name;
  std::string head =
      "{\"name\":" + json_string(spec.name) + ",\"claim\":" + json_string(spec.claim) +
      ",\"paper\":" + json_string(spec.paper_ref) + ",\"tier\":" + json_string(to_string(tier));
  if (!spec.run) {
    o.status = "skipped";
    o.json = head + ",\"status\":\"skipped\",\"seconds\":0,\"reason\":" +
             json_string("not built yet: needs " + spec.missing) + ",\"criteria\":[]}";
    return o;
  }
  const std::string key = cache_key(case_dir, tier);
  const bool clean = std::string(git_sha()).find("dirty") == std::string::npos;
  if (clean && fs::exists(work_dir / "cache_key") && read_text(work_dir / "cache_key") == key &&
      fs::exists(work_dir / "result.json")) {
    o.json = read_text(work_dir / "result.json");
    o.reused = true;
    const auto s = o.json.find("\"status\":\"");
    o.status =
        s == std::string::npos ? "fail" : o.json.substr(s + 10, o.json.find('"', s + 10) - s - 10);
    return o;
  }
  fs::create_directories(work_dir);
  const auto criteria = read_criteria(case_dir / "criteria.txt");
  const auto start = std::chrono::steady_clock::now();
  CaseOutput out;
  std::string error;
  try {
    out = spec.run(CaseContext{tier, case_dir, work_dir});
  } catch (const std::exception& e) {
    error = e.what();
  }
  o.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

  // Figures: the case's figures.py (Debian's python3 with matplotlib and h5py).
  if (error.empty() && fs::exists(case_dir / "figures.py")) {
    const std::string cmd = "/usr/bin/python3 '" + (case_dir / "figures.py").string() + "' '" +
                            work_dir.string() + "' > '" + (work_dir / "figures.log").string() +
                            "' 2>&1";
    if (std::system(cmd.c_str()) != 0)
      out.notes.push_back("figures.py failed: see " + (work_dir / "figures.log").string());
  }

  bool all_pass = error.empty();
  std::string crit = "[";
  for (const auto& c : criteria) {
    if (!c.applies(tier))
      continue;
    const auto it = out.values.find(c.name);
    const bool have = it != out.values.end();
    const Measurement m = have ? it->second : Measurement{NAN, NAN};
    const bool pass = have && passes(c, m);
    all_pass = all_pass && pass;
    crit += std::string(crit.size() > 1 ? "," : "") + "{\"name\":" + json_string(c.name) +
            ",\"value\":" + json_number(m.value) + ",\"error\":" + json_number(m.error) +
            ",\"target\":" + json_number(c.target) + ",\"tolerance\":" + json_number(c.tolerance) +
            ",\"kind\":" + json_string(c.kind) + ",\"source\":" + json_string(c.source) +
            ",\"pass\":" + (pass ? "true" : "false") + "}";
  }
  crit += "]";
  std::string values = "{";
  for (const auto& [name, m] : out.values)
    values += std::string(values.size() > 1 ? "," : "") + json_string(name) + ":[" +
              json_number(m.value) + "," + json_number(m.error) + "]";
  values += "}";
  std::string notes = "[";
  for (const auto& n : out.notes)
    notes += std::string(notes.size() > 1 ? "," : "") + json_string(n);
  if (!error.empty())
    notes += std::string(notes.size() > 1 ? "," : "") + json_string("run failed: " + error);
  notes += "]";
  o.status = !error.empty() ? "fail" : out.info_only ? "info" : all_pass ? "pass" : "fail";
  std::ostringstream sec;
  sec << std::fixed << std::setprecision(2) << o.seconds;
  o.json = head + ",\"status\":" + json_string(o.status) + ",\"seconds\":" + sec.str() +
           ",\"git_sha\":" + json_string(git_sha()) + ",\"version\":" + json_string(version()) +
           ",\"inputs\":" + json_string(case_dir.string()) + ",\"criteria\":" + crit +
           ",\"values\":" + values + ",\"notes\":" + notes + "}";
  write_text(work_dir / "result.json", o.json);
  write_text(work_dir / "cache_key", key);
  return o;
}

int make_report(const fs::path& report) {
  const std::string cmd =
      "/usr/bin/python3 '" + (source_dir / "validation" / "report.py").string() + "' '" +
      (report / "results.json").string() + "' '" + (binary_dir / "validation").string() + "' '" +
      (source_dir / "validation" / "cases").string() + "' '" + (report / "index.html").string() +
      "'";
  return std::system(cmd.c_str()) == 0 ? exit_ok : exit_failure;
}

} // namespace

int run_validate(const Args& args) {
  Tier tier = Tier::quick;
  std::set<std::string> only;
  bool estimate = false;
  unsigned jobs = 1;
  fs::path report = binary_dir / "report";
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a == "--tier" && i + 1 < args.size()) {
      const std::string t = args[++i];
      if (t != "quick" && t != "paper")
        throw InputError("--tier", t, "one of quick, paper");
      tier = t == "quick" ? Tier::quick : Tier::paper;
    } else if (a == "--cases") {
      while (i + 1 < args.size() && args[i + 1].rfind("--", 0) != 0)
        only.insert(args[++i]);
    } else if (a == "--jobs" && i + 1 < args.size()) {
      const std::string v = args[++i];
      if (v.empty() || v.find_first_not_of("0123456789") != std::string::npos || v == "0" ||
          v.size() > 3)
        throw InputError("--jobs", v, "a positive integer");
      jobs = static_cast<unsigned>(std::stoul(v));
    } else if (a == "--estimate") {
      estimate = true;
    } else if (a == "--output" && i + 1 < args.size()) {
      report = args[++i];
    } else {
      throw InputError("argument", a,
                       "one of --tier quick|paper, --cases NAME..., --jobs N, --estimate, "
                       "--output DIR");
    }
  }
  for (const auto& n : only) {
    bool known = false;
    for (const auto& c : registry())
      known = known || n == c.name;
    if (!known)
      throw InputError("--cases", n, "a case folder name under validation/cases/");
  }
  std::vector<const CaseSpec*> selected;
  for (const auto& c : registry())
    if (only.empty() || only.count(c.name))
      selected.push_back(&c);

  if (estimate) {
    double total = 0;
    for (const auto* c : selected) {
      const double s = tier == Tier::quick ? c->quick_seconds : c->paper_seconds;
      if (c->run) {
        std::cout << "  " << c->name << ": about " << s << " s\n";
        total += s;
      } else {
        std::cout << "  " << c->name << ": cannot run yet (needs " << c->missing << ")\n";
      }
    }
    std::cout << "total: about " << total << " s on 2 cores (tier " << to_string(tier) << ")\n";
    return exit_ok;
  }

  const bool tty = isatty(STDOUT_FILENO);
  std::cout << "enduring validate: tier " << to_string(tier) << ", " << selected.size()
            << " cases, git " << git_sha() << "\n";
  std::vector<Outcome> outcomes(selected.size());
  std::size_t next = 0, done = 0;
  const auto start = std::chrono::steady_clock::now();
  // Cases run `jobs` at a time, in order; results are reported in order.
  while (next < selected.size()) {
    std::vector<std::future<Outcome>> batch;
    std::vector<std::size_t> ids;
    for (unsigned j = 0; j < jobs && next < selected.size(); ++j, ++next) {
      ids.push_back(next);
      if (tty)
        std::cout << "\r  running " << selected[next]->name << " (" << done + 1 << "/"
                  << selected.size() << ")\x1b[K" << std::flush;
      batch.push_back(std::async(std::launch::async, run_case, std::cref(*selected[next]), tier));
    }
    for (std::size_t j = 0; j < batch.size(); ++j) {
      outcomes[ids[j]] = batch[j].get();
      ++done;
      const auto& o = outcomes[ids[j]];
      std::cout << (tty ? "\r\x1b[K" : "") << "  " << selected[ids[j]]->name << ": " << o.status;
      if (o.reused)
        std::cout << " (reused: inputs, code and tier unchanged)";
      else if (o.status == "skipped")
        std::cout << " (not built yet: needs " << selected[ids[j]]->missing << ")";
      else
        std::cout << " (" << std::fixed << std::setprecision(1) << o.seconds << " s)";
      std::cout << "\n";
    }
  }
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

  fs::create_directories(report);
  std::string json = "{\"tier\":" + json_string(to_string(tier)) +
                     ",\"git_sha\":" + json_string(git_sha()) +
                     ",\"version\":" + json_string(version()) +
                     ",\"seconds\":" + json_number(seconds) + ",\"cases\":[";
  std::map<std::string, int> counts;
  for (std::size_t i = 0; i < outcomes.size(); ++i) {
    json += (i ? ",\n" : "\n") + outcomes[i].json;
    ++counts[outcomes[i].status];
  }
  json += "\n]}\n";
  write_text(report / "results.json", json);
  const int report_rc = make_report(report);

  std::cout << "enduring validate: " << counts["pass"] << " pass, " << counts["fail"] << " fail, "
            << counts["info"] << " info, " << counts["skipped"] << " skipped (not built yet) in "
            << std::fixed << std::setprecision(1) << seconds << " s\n"
            << "report: " << (report / "index.html").string()
            << (report_rc == 0 ? "" : " (report generation FAILED)") << "\n"
            << "results: " << (report / "results.json").string() << "\n";
  return counts["fail"] > 0 || report_rc != 0 ? exit_failure : exit_ok;
}

int run_report(const Args& args) {
  if (!args.empty())
    throw InputError("argument", args[0], "enduring report takes no arguments");
  const fs::path report = binary_dir / "report";
  if (!fs::exists(report / "results.json"))
    throw InputError("results", (report / "results.json").string(),
                     "run `enduring validate` first: there are no stored results");
  const int rc = make_report(report);
  std::cout << "report: " << (report / "index.html").string() << "\n";
  return rc;
}

} // namespace enduring::cli
