// Driving histories shared by `dem` (shear rate), `point` (shear rate) and `couette`
// (angular velocity or torque of the inner cylinder). A schedule is a sequence of segments,
// each with a duration, times counted from the segment's start:
//
//   steady(rate=R, duration=D)                     value R
//   stop(duration=D)                               value 0
//   oscillate(amplitude=A, period=T, phase=P, cycles=C)
//                                                  value A sin(2 pi tau/T + P), duration C*T
//   perturb(amplitude=A, kick_rate=K, duration=D [, rate=R])
//                                                  value R (default 0) with environmental
//                                                  perturbations on (paper Sec. IV): random
//                                                  kicks in the DEM, c_p/a rates in the law
//   ramp(from=F, to=G, duration=D)                 value F + (G-F) tau/D
//
// Text form: segments separated by ';', e.g. "steady(rate=0.1, duration=300); stop(duration=5)".
// Segment i covers [t_i, t_{i+1}); the schedule's end time belongs to the last segment.
#pragma once

#include <string>
#include <vector>

namespace enduring {

enum class SegmentKind { steady, stop, oscillate, perturb, ramp };
enum class DrivenQuantity { shear_rate, angular_velocity, torque };

std::string to_string(SegmentKind k);
std::string to_string(DrivenQuantity q);
/// Parses "shear rate", "angular velocity", "torque"; throws InputError.
DrivenQuantity driven_quantity_from_string(const std::string& s);

struct Segment {
  SegmentKind kind = SegmentKind::stop;
  double duration = 0.0;
  double rate = 0.0;           ///< steady, perturb: the value held
  double amplitude = 0.0;      ///< oscillate: rate amplitude; perturb: kick amplitude
  double period = 0.0;         ///< oscillate
  double phase = 0.0;          ///< oscillate, radians
  double cycles = 0.0;         ///< oscillate
  double kick_rate = 0.0;      ///< perturb: kicks per particle per unit time (DEM)
  double from = 0.0, to = 0.0; ///< ramp

  /// Value of the driven quantity at local time tau in [0, duration].
  double value(double tau) const;
  /// Integral of the value over local time [0, tau] (exact: the strain for a shear rate).
  double integral(double tau) const;
};

/// Where a time falls in a schedule.
struct ScheduleState {
  std::size_t segment = 0;
  double local_time = 0.0;
  double value = 0.0;
  SegmentKind kind = SegmentKind::stop;
  bool perturbed = false; ///< environmental perturbations on (a perturb segment)
};

class Schedule {
public:
  Schedule() = default;
  Schedule(std::vector<Segment> segments, DrivenQuantity quantity = DrivenQuantity::shear_rate,
           std::string units = "nondimensional");
  /// Parses the text form; a bad schedule throws InputError naming the segment, the key, the
  /// value and what is allowed. key_name is the parameter the text came from (for messages).
  static Schedule parse(const std::string& text,
                        DrivenQuantity quantity = DrivenQuantity::shear_rate,
                        std::string units = "nondimensional",
                        const std::string& key_name = "Schedule/Segments");

  const std::vector<Segment>& segments() const { return segments_; }
  DrivenQuantity quantity() const { return quantity_; }
  const std::string& units() const { return units_; }
  double end_time() const { return starts_.empty() ? 0.0 : starts_.back(); }
  double start_of(std::size_t i) const { return starts_.at(i); }

  /// State at absolute time t in [0, end_time()]; throws std::out_of_range outside.
  ScheduleState at(double t) const;
  double value(double t) const { return at(t).value; }
  /// Exact integral of the value from 0 to t (accumulated strain for a shear rate).
  double integral(double t) const;
  /// The text form, which parse() reads back to the same schedule.
  std::string to_string() const;

private:
  std::vector<Segment> segments_;
  std::vector<double> starts_; // size n+1: starts of the segments, then the end time
  DrivenQuantity quantity_ = DrivenQuantity::shear_rate;
  std::string units_ = "nondimensional";
};

} // namespace enduring
