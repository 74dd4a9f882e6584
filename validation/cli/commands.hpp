// The subcommands of `enduring`. Each takes the arguments after its name and returns an
// exit code (common/error.hpp): 0 success, 1 failure, 2 bad input or usage.
#pragma once

#include <string>
#include <vector>

namespace enduring::cli {

using Args = std::vector<std::string>;

struct Command {
  const char* name;
  const char* summary;
  const char* usage;            ///< full help text
  int (*run)(const Args& args); ///< nullptr: not built yet
  const char* missing; ///< for a command not built yet: what is missing and where it is tracked
};

const std::vector<Command>& commands();

int run_validate(const Args& args);
int run_report(const Args& args);

/// True if args contains --help or -h.
bool wants_help(const Args& args);

} // namespace enduring::cli
