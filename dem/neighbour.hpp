// Verlet pair lists built from cell lists, aware of the Lees–Edwards offset.
#pragma once

#include "dem/contact_table.hpp"
#include "dem/system.hpp"

#include <cstdint>
#include <vector>

namespace enduring::dem {

/// Builds the pairs closer than R_a + R_b + skin (minimum image) and decides when to rebuild.
/// Cells are at least 2 R_max + skin wide; a cell layer seen across the z face is searched over
/// the x range shifted by the Lees–Edwards offset (up to four cells).
class NeighbourSearch {
public:
  NeighbourSearch() = default;
  explicit NeighbourSearch(double skin) : skin_(skin) {}

  /// Builds the pair list for the current positions (inside the box, as after Box::wrap) into
  /// offsets/partners (CSR, i < j, sorted).
  void build(const System& s, double strain, std::vector<ContactTable::Index>& offsets,
             std::vector<ContactTable::Index>& partners);

  /// True when a pair not in the list may have come into contact. A pair's separation changes
  /// by its peculiar displacements (each at most `max_peculiar`) plus the affine part
  /// dz * (strain change), with |dz| <= 2 R_max + 2 max_peculiar for a pair that touches.
  bool stale(double max_peculiar, double strain) const {
    const double dg = std::abs(strain - strain_at_build_);
    return 2.0 * max_peculiar + (2.0 * r_max_ + 2.0 * max_peculiar) * dg > skin_;
  }
  /// The same with a box height that may have changed since the build (barostat): the affine
  /// z rescaling adds |dz| |L_z / L_z,build - 1| to a pair's separation change.
  bool stale(double max_peculiar, double strain, double height) const {
    const double dg = std::abs(strain - strain_at_build_);
    const double de = height_at_build_ > 0.0 ? std::abs(height / height_at_build_ - 1.0) : 0.0;
    return 2.0 * max_peculiar + (2.0 * r_max_ + 2.0 * max_peculiar) * (dg + de) > skin_;
  }

  std::size_t builds() const { return builds_; }

  /// The state that decides the next rebuild (checkpoints).
  struct State {
    double r_max = 0.0, strain_at_build = 0.0;
    std::size_t builds = 0;
    double height_at_build = 0.0; ///< box height L_z at the build (0: not recorded)
  };
  State state() const { return {r_max_, strain_at_build_, builds_, height_at_build_}; }
  void restore(const State& s) {
    r_max_ = s.r_max;
    strain_at_build_ = s.strain_at_build;
    builds_ = s.builds;
    height_at_build_ = s.height_at_build;
  }

private:
  double skin_ = 0.2;
  std::vector<std::uint32_t> cell_start_, cell_of_, members_, candidates_; ///< build buffers
  double r_max_ = 0.0;
  double strain_at_build_ = 0.0;
  double height_at_build_ = 0.0;
  std::size_t builds_ = 0;
};

} // namespace enduring::dem
