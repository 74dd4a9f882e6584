// Initial states with no contacts at t = 0 (issue 3, "Protocols"): an FCC lattice or a random
// placement at volume fraction theta_p, and random peculiar velocities.
#pragma once

#include "dem/system.hpp"

#include <cstddef>
#include <cstdint>

namespace enduring::dem {

/// The largest volume fraction of an FCC lattice of non-overlapping spheres, pi/(3 sqrt 2).
inline constexpr double fcc_max_volume_fraction = 0.74048048969306104;

/// 4 cells^3 equal spheres on an FCC lattice in a cube at volume fraction theta_p (lattice
/// constant a = (16 pi R^3 / (3 theta_p))^{1/3}, nearest-neighbour distance a/sqrt 2), at rest.
/// Throws InputError if theta_p is not in (0, 0.74048] or cells < 1.
System fcc_lattice(int cells, double volume_fraction, double radius = 1.0, double mass = 1.0);

/// n equal spheres placed at random in a cube at volume fraction theta_p, without overlaps:
/// random sequential addition at a quarter of the radius volume, then alternate growth of the
/// radii (0.5% per stage) and geometric overlap removal until the radius reaches its value.
/// Deterministic for a given seed. Throws InputError if theta_p is not in (0, 0.62].
System random_placement(std::size_t n, double volume_fraction, std::uint64_t seed,
                        double radius = 1.0, double mass = 1.0);

/// Gaussian random peculiar velocities (std::mt19937_64 with this seed) with zero total
/// momentum, scaled so that sum m |u|^2 / sum m = rms_speed^2; spins Gaussian with rms
/// rms_spin (default zero).
void assign_random_velocities(System& s, double rms_speed, std::uint64_t seed,
                              double rms_spin = 0.0);

} // namespace enduring::dem
