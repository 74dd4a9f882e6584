#include "common/params.hpp"

#include "common/error.hpp"
#include "common/text.hpp"

#include <fstream>
#include <sstream>

namespace enduring::params {

namespace {

std::string join_path(const std::vector<std::string>& sections, const std::string& key) {
  std::string out;
  for (const auto& s : sections)
    out += s + "/";
  return out + key;
}

struct Setting {
  std::vector<std::string> sections;
  std::string key, value;
  int line;
};

} // namespace

void Registry::enter(const std::string& section) {
  prm_.enter_subsection(section);
  sections_.push_back(section);
}

void Registry::leave() {
  prm_.leave_subsection();
  sections_.pop_back();
}

std::string Registry::full_key(const std::string& key) const {
  return join_path(sections_, key);
}

void Registry::declare(const std::string& key, const std::string& default_value,
                       const Patterns::PatternBase& pattern, const std::string& documentation) {
  const std::string path = full_key(key);
  if (!pattern.match(default_value))
    throw std::logic_error("default of " + path + " does not match its pattern");
  prm_.declare_entry(key, default_value, pattern, documentation);
  patterns_[path] = pattern.clone();
  values_[path] = default_value; // value store starts at the default
}

void Registry::parse_file(const std::string& path) {
  std::ifstream in(path);
  if (!in)
    throw InputError("parameter file", path, "must be a readable .prm file");
  std::stringstream ss;
  ss << in.rdbuf();
  parse_string(ss.str(), path);
}

void Registry::parse_string(const std::string& text, const std::string& source) {
  // Pass 1: read and validate everything; nothing is set unless the whole input is good.
  std::vector<Setting> settings;
  std::vector<std::string> stack;
  std::istringstream in(text);
  std::string raw, line;
  int lineno = 0, start_line = 0;
  auto where = [&](int l) { return source + ":" + std::to_string(l); };
  while (std::getline(in, raw)) {
    ++lineno;
    if (line.empty())
      start_line = lineno;
    const auto hash = raw.find('#');
    std::string part = hash == std::string::npos ? raw : raw.substr(0, hash);
    part = trim(part);
    if (!part.empty() && part.back() == '\\') {
      line += part.substr(0, part.size() - 1) + " ";
      continue;
    }
    line += part;
    line = trim(line);
    if (line.empty())
      continue;
    const std::string current = line;
    line.clear();
    if (current.rfind("subsection ", 0) == 0 || current == "subsection") {
      const std::string name = trim(current.substr(10));
      bool known = false;
      const std::string prefix = join_path(stack, name) + "/";
      for (const auto& p : patterns_)
        if (p.first.rfind(prefix, 0) == 0)
          known = true;
      if (!known) {
        std::string allowed;
        std::map<std::string, bool> seen;
        const std::string here = stack.empty() ? "" : join_path(stack, "");
        for (const auto& p : patterns_) {
          if (p.first.rfind(here, 0) != 0)
            continue;
          const std::string rest = p.first.substr(here.size());
          const auto slash = rest.find('/');
          if (slash != std::string::npos && !seen[rest.substr(0, slash)]) {
            seen[rest.substr(0, slash)] = true;
            allowed += (allowed.empty() ? "" : ", ") + rest.substr(0, slash);
          }
        }
        throw InputError(where(start_line) + ": subsection", name,
                         allowed.empty() ? "no subsections here" : "known subsections: " + allowed);
      }
      stack.push_back(name);
    } else if (current == "end") {
      if (stack.empty())
        throw InputError(where(start_line) + ": end", "end", "'end' without a matching subsection");
      stack.pop_back();
    } else if (current.rfind("set ", 0) == 0) {
      const auto eq = current.find('=');
      if (eq == std::string::npos)
        throw InputError(where(start_line) + ": set", current, "set KEY = VALUE");
      Setting s{stack, trim(current.substr(4, eq - 4)), trim(current.substr(eq + 1)), start_line};
      const std::string path = join_path(stack, s.key);
      auto it = patterns_.find(path);
      if (it == patterns_.end()) {
        std::string allowed;
        const std::string here = join_path(stack, "");
        for (const auto& p : patterns_)
          if (p.first.rfind(here, 0) == 0 && p.first.find('/', here.size()) == std::string::npos)
            allowed += (allowed.empty() ? "" : ", ") + p.first.substr(here.size());
        throw InputError(path, s.value,
                         "unknown entry (" + where(start_line) + "); entries here: " + allowed);
      }
      if (!it->second->match(s.value))
        throw InputError(
            path, s.value,
            "allowed: " + trim(it->second->description(Patterns::PatternBase::OutputStyle::Text)) +
                " (" + where(start_line) + ")");
      settings.push_back(s);
    } else {
      throw InputError(where(start_line), current,
                       "expected 'subsection NAME', 'set KEY = VALUE' or 'end'");
    }
  }
  if (!stack.empty())
    throw InputError(source + ": subsection", stack.back(), "missing 'end'");

  // Pass 2: apply.
  for (const auto& s : settings) {
    for (const auto& sec : s.sections)
      prm_.enter_subsection(sec);
    prm_.set(s.key, s.value);
    for (std::size_t i = 0; i < s.sections.size(); ++i)
      prm_.leave_subsection();
    values_[join_path(s.sections, s.key)] = s.value;
  }
}

std::string Registry::get(const std::string& path) const {
  auto it = values_.find(path);
  if (it == values_.end())
    throw std::logic_error("parameter " + path + " was never declared");
  return it->second;
}

double Registry::get_double(const std::string& path) const {
  return std::stod(get(path));
}
long Registry::get_integer(const std::string& path) const {
  return std::stol(get(path));
}
bool Registry::get_bool(const std::string& path) const {
  const std::string v = get(path);
  return v == "true" || v == "yes";
}

std::string Registry::resolved() const {
  std::ostringstream o;
  prm_.print_parameters(o, dealii::ParameterHandler::ShortPRM);
  return o.str();
}

void Registry::print_defaults(std::ostream& out) const {
  // Programs call this before parsing, so the values printed are the documented defaults.
  prm_.print_parameters(out, dealii::ParameterHandler::PRM);
}

void declare_schedule(Registry& r, const std::string& default_segments,
                      const std::string& default_quantity) {
  r.enter("Schedule");
  r.declare("Driven quantity", default_quantity,
            Patterns::Selection("shear rate|angular velocity|torque"),
            "The quantity the schedule drives: the shear rate (dem, point), the inner "
            "cylinder's angular velocity or torque (couette).");
  r.declare("Units", "nondimensional", Patterns::Selection("nondimensional|SI"),
            "Units of the segment values and durations: the paper's nondimensional units "
            "(m = R = 1, K_n = 2e5) or SI through the unit conversion.");
  r.declare("Segments", default_segments, Patterns::Anything(),
            "Segments separated by ';': steady(rate, duration), stop(duration), "
            "oscillate(amplitude, period, phase, cycles), perturb(amplitude, kick_rate, "
            "duration[, rate]), ramp(from, to, duration). Times count from each segment's start.");
  r.leave();
}

Schedule read_schedule(const Registry& r, const std::string& prefix) {
  const std::string base = prefix.empty() ? "Schedule/" : prefix + "/Schedule/";
  return Schedule::parse(r.get(base + "Segments"),
                         driven_quantity_from_string(r.get(base + "Driven quantity")),
                         r.get(base + "Units"), base + "Segments");
}

} // namespace enduring::params
