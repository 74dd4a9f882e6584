// The paper's 18 x 36 grid on the particle surface for the direction maps [P_d] of Eq. 9:
// 18 equal rows in theta (from +z, the velocity-gradient direction) and 36 equal columns in
// phi (from +x, the flow direction, towards +y).
#pragma once

#include "common/tensor.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>

namespace enduring::dem::stats {

struct DirectionGrid {
  static constexpr std::size_t rows = 18, columns = 36, cells = rows * columns;
  static constexpr double dtheta = M_PI / rows, dphi = 2.0 * M_PI / columns;

  /// Row-major cell index (row = theta, column = phi) of the unit vector n.
  static std::size_t cell(const Vec3& n) {
    const double theta = std::acos(std::clamp(n.z(), -1.0, 1.0));
    double phi = std::atan2(n.y(), n.x());
    if (phi < 0.0)
      phi += 2.0 * M_PI;
    const auto r = std::min(rows - 1, static_cast<std::size_t>(theta / dtheta));
    const auto c = std::min(columns - 1, static_cast<std::size_t>(phi / dphi));
    return r * columns + c;
  }
  /// Solid angle of a cell in row r: (cos theta_r - cos theta_{r+1}) dphi; they sum to 4 pi.
  static double solid_angle(std::size_t r) {
    return (std::cos(double(r) * dtheta) - std::cos(double(r + 1) * dtheta)) * dphi;
  }
  static double theta_centre(std::size_t r) { return (double(r) + 0.5) * dtheta; }
  static double phi_centre(std::size_t c) { return (double(c) + 0.5) * dphi; }
};

} // namespace enduring::dem::stats
