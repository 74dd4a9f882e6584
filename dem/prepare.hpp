// Initial states with no contacts at t = 0 (issue 3, "Protocols"): an FCC lattice or a random
// placement at volume fraction theta_p, and random peculiar velocities; sphere sizes from a
// distribution (polydisperse random placement).
#pragma once

#include "dem/system.hpp"

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace enduring::dem {

/// The largest volume fraction of an FCC lattice of non-overlapping spheres, pi/(3 sqrt 2).
inline constexpr double fcc_max_volume_fraction = 0.74048048969306104;

/// 4 cells^3 equal spheres on an FCC lattice in a cube at volume fraction theta_p (lattice
/// constant a = (16 pi R^3 / (3 theta_p))^{1/3}, nearest-neighbour distance a/sqrt 2), at rest.
/// Throws InputError if theta_p is not in (0, 0.74048] or cells < 1. (Equal spheres only:
/// `enduring dem` refuses Preparation = fcc with a size distribution.)
System fcc_lattice(int cells, double volume_fraction, double radius = 1.0, double mass = 1.0);

/// n equal spheres placed at random in a cube at volume fraction theta_p, without overlaps:
/// random sequential addition at a quarter of the radius volume, then alternate growth of the
/// radii (0.5% per stage) and geometric overlap removal until the radius reaches its value.
/// Deterministic for a given seed. Throws InputError if theta_p is not in (0, 0.62].
System random_placement(std::size_t n, double volume_fraction, std::uint64_t seed,
                        double radius = 1.0, double mass = 1.0);

/// A distribution of sphere radii about R (case.prm: Particles/Radius, Radius distribution,
/// Radius spread). mono: every radius R. uniform: radii uniform in [R(1 - s), R(1 + s)]
/// (mean R, standard deviation R s/sqrt 3), s in [0, 0.9]. lognormal: ln(r/R) normal with
/// standard deviation sigma = s (median R), truncated at +-3 sigma (redrawn outside), s in
/// [0, 0.5]. A spread of 0 is monodisperse whatever the kind.
struct RadiusDistribution {
  enum class Kind { mono, uniform, lognormal };
  Kind kind = Kind::mono;
  double radius = 1.0; ///< R: every radius (mono), the mean (uniform), the median (lognormal)
  double spread = 0.0; ///< s (uniform) or sigma of ln r (lognormal)
  static constexpr double max_uniform_spread = 0.9;
  static constexpr double max_lognormal_spread = 0.5;
  static constexpr double lognormal_cut = 3.0; ///< |ln(r/R)| <= lognormal_cut sigma

  bool monodisperse() const { return kind == Kind::mono || spread == 0.0; }
  /// The smallest and the largest radius the distribution can give.
  double min() const;
  double max() const;
};

/// Parses mono | uniform | lognormal; throws InputError(key, ...) otherwise.
RadiusDistribution::Kind parse_radius_distribution(const std::string& text, const std::string& key);
const char* radius_distribution_name(RadiusDistribution::Kind kind);

/// n radii drawn from d with std::mt19937_64 seeded with `seed` (n copies of R, drawing
/// nothing, if d is monodisperse). Throws InputError if the spread is outside the kind's range.
std::vector<double> draw_radii(std::size_t n, const RadiusDistribution& d, std::uint64_t seed);

/// Masses for a constant density: m_i = mass (r_i/radius)^3, so that a sphere of radius R has
/// the mass `mass` (the monodisperse case keeps m = 1 in the paper's units).
std::vector<double> constant_density_masses(const std::vector<double>& radii, double radius,
                                            double mass);

/// Random placement of spheres with these radii and masses (particle i: radii[i], masses[i],
/// moment of inertia 2/5 m_i r_i^2) in a cube at volume fraction theta_p counting the actual
/// sphere volumes, side (sum 4/3 pi r_i^3 / theta_p)^{1/3}. The same algorithm as the
/// monodisperse random_placement: random sequential addition with every radius at a quarter of
/// its volume, then growth of all radii by 0.5% per stage (each stopping at its own value)
/// with geometric overlap removal. With equal radii and masses it is bitwise that function.
/// Deterministic for a given seed. Throws InputError if theta_p is not in (0, 0.62].
System random_placement(const std::vector<double>& radii, const std::vector<double>& masses,
                        double volume_fraction, std::uint64_t seed);

/// Gaussian random peculiar velocities (std::mt19937_64 with this seed) with zero total
/// momentum, scaled so that sum m |u|^2 / sum m = rms_speed^2; spins Gaussian with rms
/// rms_spin (default zero).
void assign_random_velocities(System& s, double rms_speed, std::uint64_t seed,
                              double rms_spin = 0.0);

} // namespace enduring::dem
