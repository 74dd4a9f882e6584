#include "common/text.hpp"

#include "common/error.hpp"

#include <cmath>
#include <cstdlib>
#include <sstream>

namespace enduring {

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r\n");
  if (b == std::string::npos)
    return "";
  const auto e = s.find_last_not_of(" \t\r\n");
  return s.substr(b, e - b + 1);
}

std::vector<double> parse_number_list(const std::string& text, const std::string& key,
                                      const std::string& allowed) {
  std::vector<double> v;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    item = trim(item);
    if (item.empty())
      continue;
    char* end = nullptr;
    const double x = std::strtod(item.c_str(), &end);
    if (end == nullptr || *end != '\0' || !std::isfinite(x))
      throw InputError(key, text, allowed);
    v.push_back(x);
  }
  return v;
}

} // namespace enduring
