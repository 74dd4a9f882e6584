#include "validation/case.hpp"

#include "common/error.hpp"

#include <cstdlib>
#include <fstream>
#include <sstream>

namespace enduring::validation {

std::string to_string(Tier t) {
  return t == Tier::quick ? "quick" : "paper";
}

std::vector<Criterion> read_criteria(const std::filesystem::path& file) {
  std::ifstream in(file);
  if (!in)
    throw InputError("criteria file", file.string(), "must exist and be readable");
  std::vector<Criterion> out;
  std::string line;
  int lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    const auto hash = line.find('#');
    const std::string body = hash == std::string::npos ? line : line.substr(0, hash);
    std::istringstream ss(body);
    Criterion c;
    std::string target, tol;
    if (!(ss >> c.name))
      continue;
    const std::string where = file.string() + ":" + std::to_string(lineno);
    if (!(ss >> target >> tol >> c.kind >> c.tiers))
      throw InputError(where, line, "name target tolerance kind tiers source...");
    char* end = nullptr;
    c.target = std::strtod(target.c_str(), &end);
    if (*end != '\0')
      throw InputError(where + " target", target, "a number");
    c.tolerance = std::strtod(tol.c_str(), &end);
    if (*end != '\0' || c.tolerance < 0)
      throw InputError(where + " tolerance", tol, "a number >= 0");
    if (c.kind != "abs" && c.kind != "rel" && c.kind != "max" && c.kind != "min" &&
        c.kind != "sigma")
      throw InputError(where + " kind", c.kind, "one of abs, rel, max, min, sigma");
    if (c.tiers != "all" && c.tiers != "quick" && c.tiers != "paper")
      throw InputError(where + " tiers", c.tiers, "one of all, quick, paper");
    std::getline(ss, c.source);
    const auto b = c.source.find_first_not_of(" \t");
    c.source = b == std::string::npos ? "" : c.source.substr(b);
    if (c.source.empty())
      throw InputError(where + " source", "", "say where the tolerance comes from");
    out.push_back(c);
  }
  return out;
}

} // namespace enduring::validation
