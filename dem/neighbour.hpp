// Verlet pair lists built from cell lists, aware of the Lees–Edwards offset.
#pragma once

#include "dem/contact_table.hpp"
#include "dem/system.hpp"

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

  std::size_t builds() const { return builds_; }

  /// The state that decides the next rebuild (checkpoints).
  struct State {
    double r_max = 0.0, strain_at_build = 0.0;
    std::size_t builds = 0;
  };
  State state() const { return {r_max_, strain_at_build_, builds_}; }
  void restore(const State& s) {
    r_max_ = s.r_max;
    strain_at_build_ = s.strain_at_build;
    builds_ = s.builds;
  }

private:
  double skin_ = 0.2;
  double r_max_ = 0.0;
  double strain_at_build_ = 0.0;
  std::size_t builds_ = 0;
};

} // namespace enduring::dem
