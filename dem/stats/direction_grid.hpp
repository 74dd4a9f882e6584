// The paper's 18 x 36 grid on the particle surface for the direction maps [P_d] of Eq. 9:
// 18 equal rows in theta (from +z, the velocity-gradient direction) and 36 equal columns in
// phi (from +x, the flow direction, towards +y).
#pragma once

#include "common/tensor.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>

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
  /// cell(n), the same index for every n, found without acos and atan2 (the statistics sample
  /// every contact twice per sample): the row from n_z and the column from the pseudo-angle
  /// n_x / (|n_x| + |n_y|) through lookup tables, each settled by comparisons with the cell
  /// edges (cos of the row edges; the sign of the cross product with the column edge
  /// directions). Where n is within `margin` of an edge (in n_z, in n_y, or in that cross
  /// product: at least `margin` in angle) it returns cell(n) itself: cell() rounds acos, atan2,
  /// the 2 pi shift and the division to within a few 1e-16 of the exact edges, so further from
  /// them both find the same cell (tests/stats DirectionMaps.FastCellEqualsCell).
  static std::size_t fast_cell(const Vec3& n, double margin = 1e-9) {
    const Tables& t = tables();
    const double z = n.z(), x = n.x(), y = n.y();
    if (!(std::abs(z) <= 1.0) || !(std::abs(y) >= margin))
      return cell(n); // NaN, |n_z| > 1 (clamped there), phi near 0 or pi
    // Row r: E[r + 1] < z <= E[r] with E[r] = cos(r dtheta); up = E[r] - z and dn = z - E[r + 1]
    // (1 where the row has no such edge).
    std::size_t r = t.row_guess[std::min<std::size_t>(Tables::buckets - 1,
                                                      std::size_t((1.0 - z) * Tables::half))];
    double up = r > 0 ? t.row_edge[r] - z : 1.0, dn = r + 1 < rows ? z - t.row_edge[r + 1] : 1.0;
    while (dn <= 0.0) {
      ++r;
      up = -dn;
      dn = r + 1 < rows ? z - t.row_edge[r + 1] : 1.0;
    }
    while (up < 0.0) {
      --r;
      dn = -up;
      up = r > 0 ? t.row_edge[r] - z : 1.0;
    }
    if (up < margin || dn < margin)
      return cell(n);
    // Column c of the half y > 0 (the half y < 0 is the same turned by pi: columns + 18): beyond
    // edge c (lo > 0), not beyond edge c + 1 (hi <= 0), lo = |p| sin(phi - c dphi).
    const bool lower = y < 0.0;
    const double px = lower ? -x : x, py = std::abs(y);
    const double a = px / (std::abs(px) + py); // 1 at phi = 0, decreasing to -1 at pi
    std::size_t c = t.col_guess[std::min<std::size_t>(Tables::buckets - 1,
                                                      std::size_t((1.0 - a) * Tables::half))];
    constexpr std::size_t half_columns = columns / 2;
    const auto beyond = [&](std::size_t e) { return t.col_cos[e] * py - t.col_sin[e] * px; };
    double lo = c > 0 ? beyond(c) : 1.0, hi = c + 1 < half_columns ? beyond(c + 1) : -1.0;
    while (hi > 0.0) {
      ++c;
      lo = hi;
      hi = c + 1 < half_columns ? beyond(c + 1) : -1.0;
    }
    while (lo <= 0.0) {
      --c;
      hi = lo;
      lo = c > 0 ? beyond(c) : 1.0;
    }
    if (lo < margin || -hi < margin)
      return cell(n);
    return r * columns + (lower ? c + half_columns : c);
  }
  /// Solid angle of a cell in row r: (cos theta_r - cos theta_{r+1}) dphi; they sum to 4 pi.
  static double solid_angle(std::size_t r) {
    return (std::cos(double(r) * dtheta) - std::cos(double(r + 1) * dtheta)) * dphi;
  }
  static double theta_centre(std::size_t r) { return (double(r) + 0.5) * dtheta; }
  static double phi_centre(std::size_t c) { return (double(c) + 0.5) * dphi; }

private:
  /// fast_cell's tables: the edges and, per bucket of n_z (rows) or of the pseudo-angle
  /// (columns of the upper half), a cell near it (a bucket, 1/512 wide, is narrower than any
  /// cell: a row spans at least 1 - cos(dtheta) = 0.015 in n_z, a column at least dphi / 2 in
  /// the pseudo-angle).
  struct Tables {
    static constexpr std::size_t buckets = 1024;
    static constexpr double half = 0.5 * double(buckets);
    std::array<double, rows + 1> row_edge{};
    std::array<double, columns / 2 + 1> col_cos{}, col_sin{};
    std::array<std::uint8_t, buckets> row_guess{}, col_guess{};
  };
  static const Tables& tables() {
    static const Tables t = [] {
      Tables u;
      for (std::size_t r = 0; r <= rows; ++r)
        u.row_edge[r] = std::cos(double(r) * dtheta);
      for (std::size_t c = 0; c <= columns / 2; ++c) {
        u.col_cos[c] = std::cos(double(c) * dphi);
        u.col_sin[c] = std::sin(double(c) * dphi);
      }
      for (std::size_t b = 0; b < Tables::buckets; ++b) {
        const double mid = 1.0 - (double(b) + 0.5) / Tables::half; // z, or the pseudo-angle
        u.row_guess[b] = std::uint8_t(cell(Vec3(std::sqrt(1.0 - mid * mid), 0.0, mid)) / columns);
        u.col_guess[b] = std::uint8_t(cell(Vec3(mid, 1.0 - std::abs(mid), 0.0)) % columns);
      }
      return u;
    }();
    return t;
  }
};

} // namespace enduring::dem::stats
