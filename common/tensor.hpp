// Tensor vocabulary: 3-vectors and 3x3 tensors are Eigen fixed-size types.
// Frame (ARCHITECTURE.md): flow along x, velocity gamma_dot z e_x, vorticity along y.
#pragma once

#include <Eigen/Dense>

#include <vector>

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

/// 3-vectors as a flat row-major [n,3] array (HDF5 datasets) and back.
inline std::vector<double> flatten(const std::vector<Vec3>& v) {
  std::vector<double> out;
  out.reserve(3 * v.size());
  for (const auto& x : v)
    out.insert(out.end(), {x.x(), x.y(), x.z()});
  return out;
}
inline std::vector<Vec3> unflatten(const std::vector<double>& v) {
  std::vector<Vec3> out(v.size() / 3);
  for (std::size_t i = 0; i < out.size(); ++i)
    out[i] = Vec3(v[3 * i], v[3 * i + 1], v[3 * i + 2]);
  return out;
}

} // namespace enduring
