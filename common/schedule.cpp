#include "common/schedule.hpp"

#include "common/error.hpp"
#include "common/text.hpp"
#include "common/units.hpp"

#include <cmath>
#include <cstdlib>
#include <iomanip>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>

namespace enduring {

std::string to_string(SegmentKind k) {
  switch (k) {
  case SegmentKind::steady:
    return "steady";
  case SegmentKind::stop:
    return "stop";
  case SegmentKind::oscillate:
    return "oscillate";
  case SegmentKind::perturb:
    return "perturb";
  case SegmentKind::ramp:
    return "ramp";
  }
  return "?";
}

std::string to_string(DrivenQuantity q) {
  switch (q) {
  case DrivenQuantity::shear_rate:
    return "shear rate";
  case DrivenQuantity::angular_velocity:
    return "angular velocity";
  case DrivenQuantity::torque:
    return "torque";
  }
  return "?";
}

DrivenQuantity driven_quantity_from_string(const std::string& s) {
  if (s == "shear rate")
    return DrivenQuantity::shear_rate;
  if (s == "angular velocity")
    return DrivenQuantity::angular_velocity;
  if (s == "torque")
    return DrivenQuantity::torque;
  throw InputError("Schedule/Driven quantity", s, "one of: shear rate, angular velocity, torque");
}

double Segment::value(double tau) const {
  switch (kind) {
  case SegmentKind::steady:
  case SegmentKind::perturb:
    return rate;
  case SegmentKind::stop:
    return 0.0;
  case SegmentKind::oscillate:
    return amplitude * std::sin(2.0 * units::pi * tau / period + phase);
  case SegmentKind::ramp:
    return from + (to - from) * tau / duration;
  }
  return 0.0;
}

double Segment::integral(double tau) const {
  switch (kind) {
  case SegmentKind::steady:
  case SegmentKind::perturb:
    return rate * tau;
  case SegmentKind::stop:
    return 0.0;
  case SegmentKind::oscillate: {
    const double w = 2.0 * units::pi / period;
    return amplitude / w * (std::cos(phase) - std::cos(w * tau + phase));
  }
  case SegmentKind::ramp:
    return from * tau + 0.5 * (to - from) * tau * tau / duration;
  }
  return 0.0;
}

Schedule::Schedule(std::vector<Segment> segments, DrivenQuantity quantity, std::string units)
    : segments_(std::move(segments)), quantity_(quantity), units_(std::move(units)) {
  starts_.reserve(segments_.size() + 1);
  double t = 0.0;
  starts_.push_back(t);
  for (const auto& s : segments_) {
    t += s.duration;
    starts_.push_back(t);
  }
}

ScheduleState Schedule::at(double t) const {
  const double end = end_time();
  if (segments_.empty() || !(t >= 0.0) || t > end * (1.0 + 1e-12) + 1e-300)
    throw std::out_of_range("schedule: time " + std::to_string(t) + " outside [0, " +
                            std::to_string(end) + "]");
  std::size_t i = 0;
  while (i + 1 < segments_.size() && t >= starts_[i + 1])
    ++i;
  ScheduleState s;
  s.segment = i;
  s.local_time = std::min(t - starts_[i], segments_[i].duration);
  s.kind = segments_[i].kind;
  s.value = segments_[i].value(s.local_time);
  s.perturbed = s.kind == SegmentKind::perturb;
  return s;
}

double Schedule::integral(double t) const {
  ScheduleState s = at(t);
  double sum = 0.0;
  for (std::size_t i = 0; i < s.segment; ++i)
    sum += segments_[i].integral(segments_[i].duration);
  return sum + segments_[s.segment].integral(s.local_time);
}

namespace {

std::string fmt(double v) {
  std::ostringstream o;
  o << std::setprecision(17) << v;
  return o.str();
}

struct SegmentSpec {
  SegmentKind kind;
  std::set<std::string> required, optional;
};

const std::map<std::string, SegmentSpec>& specs() {
  static const std::map<std::string, SegmentSpec> s = {
      {"steady", {SegmentKind::steady, {"rate", "duration"}, {}}},
      {"stop", {SegmentKind::stop, {"duration"}, {}}},
      {"oscillate", {SegmentKind::oscillate, {"amplitude", "period", "cycles"}, {"phase"}}},
      {"perturb", {SegmentKind::perturb, {"amplitude", "kick_rate", "duration"}, {"rate"}}},
      {"ramp", {SegmentKind::ramp, {"from", "to", "duration"}, {}}},
  };
  return s;
}

std::string join(const std::set<std::string>& s) {
  std::string out;
  for (const auto& k : s)
    out += (out.empty() ? "" : ", ") + k;
  return out;
}

} // namespace

Schedule Schedule::parse(const std::string& text, DrivenQuantity quantity, std::string units,
                         const std::string& key_name) {
  std::vector<Segment> segments;
  std::stringstream ss(text);
  std::string item;
  int index = 0;
  while (std::getline(ss, item, ';')) {
    item = trim(item);
    if (item.empty())
      continue;
    ++index;
    const std::string where = key_name + " segment " + std::to_string(index);
    const auto open = item.find('(');
    const auto close = item.rfind(')');
    if (open == std::string::npos || close == std::string::npos || close < open ||
        trim(item.substr(close + 1)) != "")
      throw InputError(where, item,
                       "a segment is KIND(key=value, ...), KIND one of steady, stop, "
                       "oscillate, perturb, ramp");
    const std::string name = trim(item.substr(0, open));
    const auto spec_it = specs().find(name);
    if (spec_it == specs().end())
      throw InputError(where, name, "one of steady, stop, oscillate, perturb, ramp");
    const SegmentSpec& spec = spec_it->second;
    std::map<std::string, double> values;
    std::stringstream args(item.substr(open + 1, close - open - 1));
    std::string arg;
    while (std::getline(args, arg, ',')) {
      arg = trim(arg);
      if (arg.empty())
        continue;
      const auto eq = arg.find('=');
      const std::string key = eq == std::string::npos ? arg : trim(arg.substr(0, eq));
      if (eq == std::string::npos)
        throw InputError(where + " " + name, arg, "arguments are key=value");
      if (!spec.required.count(key) && !spec.optional.count(key)) {
        std::string allowed = join(spec.required);
        if (!spec.optional.empty())
          allowed += ", optional " + join(spec.optional);
        throw InputError(where + " " + name + "." + key, trim(arg.substr(eq + 1)),
                         "unknown argument; " + name + " takes " + allowed);
      }
      const std::string vtext = trim(arg.substr(eq + 1));
      char* end = nullptr;
      const double v = std::strtod(vtext.c_str(), &end);
      if (vtext.empty() || end == nullptr || *end != '\0' || !std::isfinite(v))
        throw InputError(where + " " + name + "." + key, vtext, "a finite number");
      if (values.count(key))
        throw InputError(where + " " + name + "." + key, vtext, "given twice");
      values[key] = v;
    }
    for (const auto& r : spec.required)
      if (!values.count(r))
        throw InputError(where + " " + name + "." + r, "",
                         "required (" + name + " takes " + join(spec.required) + ")");
    Segment s;
    s.kind = spec.kind;
    auto get = [&](const char* k, double dflt = 0.0) {
      auto it = values.find(k);
      return it == values.end() ? dflt : it->second;
    };
    auto positive = [&](const char* k) {
      if (!(values.at(k) > 0.0))
        throw InputError(where + " " + name + "." + k, fmt(values.at(k)), "must be > 0");
      return values.at(k);
    };
    auto non_negative = [&](const char* k) {
      if (values.at(k) < 0.0)
        throw InputError(where + " " + name + "." + k, fmt(values.at(k)), "must be >= 0");
      return values.at(k);
    };
    switch (s.kind) {
    case SegmentKind::steady:
      s.rate = get("rate");
      s.duration = positive("duration");
      break;
    case SegmentKind::stop:
      s.duration = positive("duration");
      break;
    case SegmentKind::oscillate:
      s.amplitude = get("amplitude");
      s.period = positive("period");
      s.cycles = positive("cycles");
      s.phase = get("phase");
      s.duration = s.cycles * s.period;
      break;
    case SegmentKind::perturb:
      s.amplitude = non_negative("amplitude");
      s.kick_rate = non_negative("kick_rate");
      s.duration = positive("duration");
      s.rate = get("rate");
      break;
    case SegmentKind::ramp:
      s.from = get("from");
      s.to = get("to");
      s.duration = positive("duration");
      break;
    }
    segments.push_back(s);
  }
  if (segments.empty())
    throw InputError(key_name, text, "at least one segment, e.g. steady(rate=0.1, duration=10)");
  return Schedule(std::move(segments), quantity, std::move(units));
}

std::string Schedule::to_string() const {
  std::string out;
  for (const auto& s : segments_) {
    if (!out.empty())
      out += "; ";
    switch (s.kind) {
    case SegmentKind::steady:
      out += "steady(rate=" + fmt(s.rate) + ", duration=" + fmt(s.duration) + ")";
      break;
    case SegmentKind::stop:
      out += "stop(duration=" + fmt(s.duration) + ")";
      break;
    case SegmentKind::oscillate:
      out += "oscillate(amplitude=" + fmt(s.amplitude) + ", period=" + fmt(s.period) +
             ", phase=" + fmt(s.phase) + ", cycles=" + fmt(s.cycles) + ")";
      break;
    case SegmentKind::perturb:
      out += "perturb(amplitude=" + fmt(s.amplitude) + ", kick_rate=" + fmt(s.kick_rate) +
             ", duration=" + fmt(s.duration) + ", rate=" + fmt(s.rate) + ")";
      break;
    case SegmentKind::ramp:
      out +=
          "ramp(from=" + fmt(s.from) + ", to=" + fmt(s.to) + ", duration=" + fmt(s.duration) + ")";
      break;
    }
  }
  return out;
}

} // namespace enduring
