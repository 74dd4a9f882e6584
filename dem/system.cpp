#include "dem/system.hpp"

#include "common/units.hpp"

#include <algorithm>

namespace enduring::dem {

double System::max_radius() const {
  return radius.empty() ? 0.0 : *std::max_element(radius.begin(), radius.end());
}

double System::volume_fraction() const {
  double v = 0.0;
  for (const double r : radius)
    v += 4.0 / 3.0 * units::pi * r * r * r;
  return v / box.volume();
}

Vec3 System::momentum() const {
  Vec3 p = Vec3::Zero();
  for (std::size_t i = 0; i < size(); ++i)
    p += mass[i] * velocity[i];
  return p;
}

} // namespace enduring::dem
