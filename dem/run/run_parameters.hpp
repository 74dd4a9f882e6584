// The parameter file of `enduring dem case.prm`: every entry documented with its range
// (--print-parameters prints them), read into plain structs for the engine and the driver.
#pragma once

#include "common/params.hpp"
#include "dem/config.hpp"
#include "dem/prepare.hpp"
#include "dem/stats/age_statistics.hpp"

#include <cstdint>
#include <string>
#include <vector>

namespace enduring::dem {

/// How the initial state is made (paper Sec. III: no contacts at t = 0).
struct PreparationSpec {
  std::string method = "fcc"; ///< fcc | random | state
  /// method = state: the state files to branch from (one for all replicas, or one per MPI rank).
  std::vector<std::string> state_files;
  std::size_t particles = 4000;
  double volume_fraction = 0.6;
  double radius = 1.0; ///< R: the mean (uniform) or median (lognormal) radius
  /// Sphere sizes (Particles/Radius distribution, Radius spread); drawn with seed + 3.
  RadiusDistribution::Kind distribution = RadiusDistribution::Kind::mono;
  double spread = 0.0;
  double density = 0.0;  ///< solid density; 0: mass 1 for radius 1 (the paper's units)
  double velocity = 0.1; ///< rms speed of the random initial (peculiar) velocities
  std::uint64_t seed = 1;
};

struct OutputSpec {
  std::string file = "run.h5";
  double sample_interval = 0.01;      ///< time between time-series samples
  std::vector<double> snapshot_times; ///< particle + contact snapshots (HDF5 and VTU)
  bool vtu = true;
  double checkpoint_seconds = 600.0; ///< wall time between checkpoints (0: only at the end)
  bool csv = false;                  ///< also write the time series as CSV
  std::vector<double> state_times;   ///< engine states to branch later runs from (sorted)
};

struct RunSpec {
  Config config;
  bool statistics = true; ///< the contact-age statistics of issue #4 (dem/stats/)
  stats::AgeStatisticsSettings statistics_settings;
  PreparationSpec preparation;
  OutputSpec output;
  std::string resolved; ///< the fully resolved parameter file (echoed into the run file)
};

/// Declares every entry of case.prm.
void declare_run_parameters(params::Registry& r);
/// Reads the parsed registry and checks what single entries cannot (dt against t_c, a volume
/// fraction the preparation cannot reach, ...). Throws InputError before any work.
RunSpec read_run_parameters(const params::Registry& r);

/// Collision time of the stiffest expected contact of two equal spheres (radius, mass): linear
/// t_c = pi/omega_d; for Hertz at the largest expected overlap (a fraction of the radius).
double stiffest_collision_time(const ContactConfig& c, double radius, double mass,
                               double max_overlap);
/// The shortest collision time of any pair of spheres the distribution can give, with masses
/// m(r) = mass (r/R)^3 (constant density; `mass` is that of a sphere of radius R). A pair
/// (a, b) has the stiffness k = K_n/R_pair (Hertz: 1.5 K_n x^{1/2}/R_pair at the overlap
/// x = Delta/R_pair = max_overlap), R_pair = 2 R_a R_b/(R_a + R_b), and the reduced mass
/// m_a m_b/(m_a + m_b). Among pairs with the same reduced mass an equal pair has the largest k
/// (power-mean inequality), and omega_d^2 = k/m_eff - (R_e/(2 m_eff))^2 of equal pairs of
/// radius r peaks at r* = R_e (3/(4 s rho))^{1/2} (k = s/r, m = rho r^3): the stiffest pair is
/// two spheres of radius clamp(r*, r_min, r_max), which is two of the smallest spheres r_min
/// unless their contact has damping ratio above sqrt(2/3) (never with the paper's constants).
/// 0 if the smallest spheres' contact is overdamped (no default time step, no check), as for
/// equal spheres. Monodisperse: exactly stiffest_collision_time(c, R, mass, max_overlap).
double stiffest_collision_time(const ContactConfig& c, const RadiusDistribution& d, double mass,
                               double max_overlap);
/// The mass of a sphere of radius R (density 0: the paper's units, m = R^3).
double sphere_mass(const PreparationSpec& p);
/// A number as the front end's error messages print it (the stream's default format).
std::string parameter_text(double v);
/// The size distribution of the preparation (R, kind, spread).
RadiusDistribution radius_distribution(const PreparationSpec& p);
/// The seed of the radii: the run's seed + 3 (placement uses seed, the velocities seed + 1, the
/// kicks of perturb segments seed + 2).
inline std::uint64_t radii_seed(const PreparationSpec& p) {
  return p.seed + 3;
}

} // namespace enduring::dem
