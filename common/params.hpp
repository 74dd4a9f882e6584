// Parameter files: deal.II ParameterHandler underneath, with one-line errors. Every program
// declares documented entries with validated ranges through a Registry, prints its defaults
// (--print-parameters), reports a bad entry as one line (key, value, what is allowed) with
// exit code 2 before doing any work, and echoes the resolved input into its output file.
#pragma once

#include "common/schedule.hpp"

#include <deal.II/base/parameter_handler.h>

#include <map>
#include <memory>
#include <ostream>
#include <string>
#include <vector>

namespace enduring::params {

namespace Patterns = dealii::Patterns;

class Registry {
public:
  Registry() = default;
  dealii::ParameterHandler& handler() { return prm_; }
  const dealii::ParameterHandler& handler() const { return prm_; }

  /// Declarations happen inside nested sections.
  void enter(const std::string& section);
  void leave();
  void declare(const std::string& key, const std::string& default_value,
               const Patterns::PatternBase& pattern, const std::string& documentation);

  /// Reads a .prm file (subsection/end/set/#, trailing '\' continues a line). Throws
  /// InputError naming the key, the value and what is allowed; nothing is set on error.
  void parse_file(const std::string& path);
  void parse_string(const std::string& text, const std::string& source = "input");

  /// Typed access by full path "Section/Subsection/Key".
  std::string get(const std::string& path) const;
  double get_double(const std::string& path) const;
  long get_integer(const std::string& path) const;
  bool get_bool(const std::string& path) const;

  /// The resolved parameters in .prm form (echoed into output files).
  std::string resolved() const;
  /// The documented defaults in .prm form (--print-parameters).
  void print_defaults(std::ostream& out) const;

private:
  std::string full_key(const std::string& key) const;
  dealii::ParameterHandler prm_;
  std::vector<std::string> sections_;
  std::map<std::string, std::unique_ptr<Patterns::PatternBase>> patterns_;
  std::map<std::string, std::string> values_;
};

/// Declares subsection "Schedule" (Driven quantity, Units, Segments) at the current level.
void declare_schedule(Registry& r, const std::string& default_segments,
                      const std::string& default_quantity = "shear rate");
/// Reads it back; prefix is the path of the enclosing section ("" at top level).
Schedule read_schedule(const Registry& r, const std::string& prefix = "");

} // namespace enduring::params
