// Shared set-ups for the dem tests.
#pragma once

#include "dem/simulation.hpp"

#include <algorithm>
#include <cmath>

namespace enduring::dem::test {

/// A steady shear-rate schedule long enough for any test.
inline Schedule steady_shear(double rate) {
  Segment s;
  s.kind = SegmentKind::steady;
  s.rate = rate;
  s.duration = 1.0e6;
  return Schedule({s});
}

/// Two unit spheres on the x axis in a large box, approaching head-on at relative speed v,
/// with a gap of `gap` between their surfaces.
inline System head_on_pair(double v, double gap) {
  System s;
  s.box.length = Vec3::Constant(40.0);
  s.add(Vec3(-1.0 - 0.5 * gap, 0, 0), Vec3(0.5 * v, 0, 0), Vec3::Zero(), 1.0, 1.0);
  s.add(Vec3(1.0 + 0.5 * gap, 0, 0), Vec3(-0.5 * v, 0, 0), Vec3::Zero(), 1.0, 1.0);
  return s;
}

/// The smallest surface gap between any two spheres (minimum image; negative: an overlap).
inline double min_gap(const System& s) {
  double gap = 1e300;
  for (std::size_t i = 0; i < s.size(); ++i)
    for (std::size_t j = i + 1; j < s.size(); ++j)
      gap = std::min(gap, s.box.minimum_image(s.position[j] - s.position[i]).norm() - s.radius[i] -
                              s.radius[j]);
  return gap;
}

/// Overlap of particles 0 and 1.
inline double overlap01(const Simulation& sim) {
  const System& s = sim.system();
  return s.radius[0] + s.radius[1] - s.box.minimum_image(s.position[1] - s.position[0]).norm();
}

} // namespace enduring::dem::test
