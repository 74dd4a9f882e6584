// Mandel (normalized Voigt) notation for symmetric 3x3 tensors and the fourth-order maps
// between them (docs/theory.md, "Tangent"). A symmetric X is the 6-vector
//
//   [X_xx, X_yy, X_zz, sqrt2 X_yz, sqrt2 X_xz, sqrt2 X_xy],
//
// so that X:Y = x.y and a fourth-order map with minor symmetries is a 6x6 matrix whose products
// and transposes are those of the tensors. Header-only, no deal.II.
#pragma once

#include "common/tensor.hpp"

namespace enduring::law {

using Vec6 = Eigen::Matrix<double, 6, 1>;
using Mat6 = Eigen::Matrix<double, 6, 6>;

namespace mandel {

inline constexpr double sqrt2 = 1.41421356237309504880;
/// Index pairs (i, j) of the six Mandel components.
inline constexpr int row[6] = {0, 1, 2, 1, 0, 0};
inline constexpr int col[6] = {0, 1, 2, 2, 2, 1};

inline Vec6 vec(const Mat3& x) {
  Vec6 v;
  v << x(0, 0), x(1, 1), x(2, 2), sqrt2 * x(1, 2), sqrt2 * x(0, 2), sqrt2 * x(0, 1);
  return v;
}

inline Mat3 mat(const Vec6& v) {
  const double s = 1.0 / sqrt2;
  Mat3 x;
  x << v(0), s * v(5), s * v(4), s * v(5), v(1), s * v(3), s * v(4), s * v(3), v(2);
  return x;
}

/// The symmetric tensor of Mandel basis element k (unit Frobenius norm).
inline Mat3 basis(int k) {
  Vec6 e = Vec6::Zero();
  e(k) = 1.0;
  return mat(e);
}

/// The 6x6 matrix of a linear map on symmetric tensors with symmetric values.
template <typename Map> Mat6 matrix_of(const Map& map) {
  Mat6 m;
  for (int k = 0; k < 6; ++k)
    m.col(k) = vec(map(basis(k)));
  return m;
}

/// X -> R X R^T (orthogonal 6x6 when R is a rotation).
inline Mat6 rotation(const Mat3& r) {
  return matrix_of([&](const Mat3& x) { return Mat3(r * x * r.transpose()); });
}

} // namespace mandel
} // namespace enduring::law
