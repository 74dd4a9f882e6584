// A validation case: what the paper claims, the criteria fixed beforehand (criteria.txt in the
// case's folder), a driver that measures, and figures. The runner (cli/validate.cpp) compares
// measured values with the criteria; drivers never see the tolerances.
#pragma once

#include <filesystem>
#include <functional>
#include <map>
#include <string>
#include <vector>

namespace enduring::validation {

enum class Tier { quick, paper };
std::string to_string(Tier t);

/// One line of criteria.txt: `name target tolerance kind tiers source...`.
struct Criterion {
  std::string name;
  double target = 0.0;
  double tolerance = 0.0;
  /// abs: |v - target| <= tol; rel: |v - target| <= tol |target|; max: v <= target;
  /// min: v >= target; sigma: |v - target| <= tol * error (error from the run's statistics).
  std::string kind = "abs";
  std::string tiers = "all"; ///< all, quick or paper
  std::string source;        ///< where the tolerance comes from
  bool applies(Tier t) const { return tiers == "all" || tiers == to_string(t); }
};

/// Reads criteria.txt; throws InputError naming the file, line and problem.
std::vector<Criterion> read_criteria(const std::filesystem::path& file);

struct Measurement {
  double value = 0.0;
  double error = 0.0; ///< one standard error, 0 where the value is deterministic
};

/// What a driver returns.
struct CaseOutput {
  std::map<std::string, Measurement> values; ///< keyed by criterion name (and extra values)
  std::vector<std::string> notes;            ///< findings shown in the report
  bool info_only = false;                    ///< status `info`: findings, no pass/fail
};

struct CaseContext {
  Tier tier = Tier::quick;
  std::filesystem::path case_dir; ///< validation/cases/NAME (inputs, criteria, figures.py)
  std::filesystem::path work_dir; ///< build/validation/NAME (data files, figures)
};

struct CaseSpec {
  std::string name;
  std::string claim;
  std::string paper_ref; ///< figure or equation of the seed paper
  double quick_seconds;  ///< expected run time, quick tier, 2 cores
  double paper_seconds;
  /// nullptr: cannot run yet; missing says why.
  std::function<CaseOutput(const CaseContext&)> run;
  std::string missing;
};

/// All cases, in order.
const std::vector<CaseSpec>& registry();

} // namespace enduring::validation
