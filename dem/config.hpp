// All physical and numerical parameters of a DEM run, as plain data (no deal.II: the lead's
// `enduring dem case.prm` driver fills this struct from the parameter file).
#pragma once

#include "common/schedule.hpp"
#include "common/units.hpp"

#include <cstdint>

namespace enduring::dem {

/// The contact model: Eq. 8 normal law, a linear tangential spring with Coulomb slip.
struct ContactConfig {
  double kn = units::paper_Kn;      ///< K_n in F_n = K_n (Delta/R_pair)^p (force units)
  double exponent = 1.0;            ///< p: 1 (linear) or 1.5 (Hertz), Eq. 8
  double damping = units::paper_Re; ///< R_e, normal dashpot resistance, Eq. 8
  bool forbid_tension = false;      ///< clip F_n at zero (the paper allows tension)
  double kt_ratio = 2.0 / 7.0;      ///< K_t = kt_ratio K_n / R_pair (project default)
  double mu = units::paper_mu;      ///< Coulomb friction coefficient
  double tangential_damping = 0.0;  ///< eta_t of the tangential dashpot (off by default)
  /// Negative control only: +1 is Eq. 8; -1 flips the sign of the normal dashpot (it then
  /// feeds energy into collisions: wrong physics that the validation smoke run must catch).
  double dashpot_sign = 1.0;
};

/// Constant normal stress in z instead of constant volume (dilation studies): the box height
/// L_z follows a first-order barostat. Each step the box strains in z at the rate
///   eps_dot_z = clamp((target_szz - sigma_zz) / |target_szz|, -1, 1) / relaxation_time,
/// with sigma_zz the mixture (contact + kinetic) normal stress of the current state in the
/// tension-positive convention of common/stress.hpp, so a compressive target is negative: a
/// packing pressed harder than the target (sigma_zz < target) expands, a looser one is
/// compacted. The particles' z and the box height are rescaled affinely (about the box centre);
/// the streaming velocity eps_dot_z z e_z enters the SLLOD equations and every contact's
/// relative velocity like the shear's, and the Lees–Edwards offset grows by L_z(t) dgamma (it
/// stays continuous while L_z changes). The relative error is clipped at 1, so the box never
/// strains faster than 1/relaxation_time. Choose relaxation_time >> dt |target| / (modulus):
/// for the paper's dense cases, relaxation_time ~ 0.1-1 settles within a few time units.
struct BarostatConfig {
  bool enabled = false;
  double target_szz = -100.0;   ///< target sigma_zz (tension positive; must be < 0)
  double relaxation_time = 1.0; ///< tau_b (time units), > 0
};

struct Config {
  ContactConfig contact;
  BarostatConfig barostat; ///< off by default: constant volume
  double dt = 1.0e-4;      ///< time step
  double skin = 0.2;       ///< Verlet skin
  unsigned threads = 1;    ///< threads within one box; results are bitwise reproducible per count
  /// Shear rate history gamma_dot(t) of the streaming velocity gamma_dot z e_x. An empty
  /// schedule means no shear; after the schedule's end the shear rate is zero. During a
  /// perturb segment (paper Sec. IV, environmental perturbations) random kicks are applied:
  /// kick_rate kicks per particle per unit time, each an impulse of m * amplitude in a random
  /// direction on one random particle and the opposite impulse on another (momentum is kept).
  Schedule shear;
  /// Accumulated strain of the initial state (a state taken from an earlier run keeps its
  /// Lees–Edwards offset L_z * initial_strain); the schedule's integral is added to it.
  double initial_strain = 0.0;
  /// Seed of the random kicks of perturb segments (std::mt19937_64).
  std::uint64_t seed = 1;
  /// Negative control only: drop the streaming difference gamma_dot dz e_x from the contact
  /// relative velocity (wrong physics; the energy-balance test must then fail).
  bool streaming_in_relative_velocity = true;

  /// Throws InputError naming the first bad entry.
  void validate() const;
};

} // namespace enduring::dem
