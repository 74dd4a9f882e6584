// Small text helpers shared by the parameter readers.
#pragma once

#include <string>
#include <vector>

namespace enduring {

/// s without leading and trailing blanks (space, tab, CR, LF).
std::string trim(const std::string& s);

/// Parses "a, b, c" (blank items skipped) into finite numbers; a bad item throws
/// InputError(key, text, allowed).
std::vector<double> parse_number_list(const std::string& text, const std::string& key,
                                      const std::string& allowed);

} // namespace enduring
