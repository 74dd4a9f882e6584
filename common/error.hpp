// One-line errors for bad input (key, value, what is allowed) and the exit codes
// every subcommand uses.
#pragma once

#include <stdexcept>
#include <string>

namespace enduring {

/// Exit codes shared by all subcommands.
enum ExitCode : int {
  exit_ok = 0,
  exit_failure = 1,  ///< a run failed or a validation criterion failed
  exit_bad_input = 2 ///< bad input or usage: nothing was run, nothing overwritten
};

/// Bad input: thrown before any work is done; printed as one line by the program.
class InputError : public std::runtime_error {
public:
  InputError(const std::string& key, const std::string& value, const std::string& allowed)
      : std::runtime_error("'" + key + "' = '" + value + "': " + allowed), key_(key), value_(value),
        allowed_(allowed) {}
  /// A bad input that is not a single key (a missing file, a bad command line).
  explicit InputError(const std::string& message) : std::runtime_error(message) {}

  const std::string& key() const { return key_; }
  const std::string& value() const { return value_; }
  const std::string& allowed() const { return allowed_; }

private:
  std::string key_, value_, allowed_;
};

} // namespace enduring
