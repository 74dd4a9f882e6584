#include "coupling/point.hpp"

#include "common/error.hpp"

#include <cmath>

namespace enduring::law {

std::vector<StressSample> run_point(const Parameters& p, const Schedule& schedule, double dt) {
  if (schedule.quantity() != DrivenQuantity::shear_rate)
    throw InputError("Schedule/Driven quantity", to_string(schedule.quantity()),
                     "the material point is driven by the shear rate");
  if (!(dt > 0.0) || !std::isfinite(dt))
    throw InputError("Time step", std::to_string(dt), "a finite number > 0");
  const Law law(p);
  State state = law.initial_state();
  std::vector<StressSample> out;
  out.push_back(StressSample{0.0, law.stress(state), Mat3::Zero()});
  for (std::size_t i = 0; i < schedule.segments().size(); ++i) {
    const Segment& seg = schedule.segments()[i];
    const double start = schedule.start_of(i);
    const auto steps = static_cast<std::size_t>(std::max(1.0, std::ceil(seg.duration / dt - 1e-9)));
    const double h = seg.duration / static_cast<double>(steps);
    const bool perturbed = seg.kind == SegmentKind::perturb;
    for (std::size_t j = 0; j < steps; ++j) {
      const double mean_rate = (seg.integral(h * (j + 1)) - seg.integral(h * j)) / h;
      Mat3 L = Mat3::Zero();
      L(0, 2) = mean_rate; // v_x = gamma_dot z
      law.step(state, L, h, perturbed);
      const double t = j + 1 == steps ? schedule.start_of(i + 1) : start + h * (j + 1);
      out.push_back(StressSample{t, law.stress(state), Mat3::Zero()});
    }
  }
  return out;
}

} // namespace enduring::law
