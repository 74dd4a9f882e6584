// Tensor vocabulary: 3-vectors and 3x3 tensors are Eigen fixed-size types.
// Frame (ARCHITECTURE.md): flow along x, velocity gamma_dot z e_x, vorticity along y.
#pragma once

#include <Eigen/Dense>

namespace enduring {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

inline Mat3 sym(const Mat3& a) {
  return 0.5 * (a + a.transpose());
}
inline Mat3 skew(const Mat3& a) {
  return 0.5 * (a - a.transpose());
}
inline double pressure_of(const Mat3& sigma) {
  return -sigma.trace() / 3.0;
}

/// Rotation by angle about a unit axis (Rodrigues), exactly orthogonal to round-off.
inline Mat3 rotation(const Vec3& unit_axis, double angle) {
  return Eigen::AngleAxisd(angle, unit_axis).toRotationMatrix();
}

} // namespace enduring
