// What the engine reports: the observables of one state, the energy ledger, and the contact
// observer interface for formation/breakage events and for sampling all current contacts (the
// later statistics layer — life spans, age spectra, direction maps — is built on it).
#pragma once

#include "common/stress.hpp"
#include "common/tensor.hpp"

#include <cstddef>
#include <cstdint>

namespace enduring::dem {

/// Energy put in by the shear and energy dissipated, accumulated since the start.
///
/// Power balance of the SLLOD equations (derivation in simulation.cpp): with the tension-positive
/// mixture stress sigma = contact + kinetic parts (common/stress.hpp),
///   d/dt (kinetic + elastic) + dissipation rate = + V gamma_dot sigma_xz,
/// so the work of the shear is the integral of V gamma_dot sigma_xz (positive in steady shear,
/// where sigma_xz > 0 with this convention).
struct EnergyLedger {
  double work_contact = 0.0; ///< integral of gamma_dot sum_c f_x dz (contact part of V sigma_xz)
  double work_kinetic = 0.0; ///< integral of -gamma_dot sum m u_x u_z (the SLLOD term, exact)
  double work_perturbation = 0.0;     ///< kinetic energy added by the random kicks
  double dissipated_normal = 0.0;     ///< normal dashpot (and the clipped force if no tension)
  double dissipated_tangential = 0.0; ///< tangential dashpot while sticking
  double dissipated_sliding = 0.0;    ///< Coulomb slip: work of the force minus stored change
  double dissipated_breakage = 0.0;   ///< tangential spring energy left when a contact breaks
  /// Barostat (Config::barostat): integral of V eps_dot_z sigma_zz, contact plus kinetic part
  /// (the same power balance with the box's z strain rate; negative while the packing expands
  /// against its compressive stress).
  double work_barostat = 0.0;

  double work_shear() const { return work_contact + work_kinetic; }
  /// All energy put in: the shear, the kicks and the barostat.
  double work() const { return work_shear() + work_perturbation + work_barostat; }
  double dissipated() const {
    return dissipated_normal + dissipated_tangential + dissipated_sliding + dissipated_breakage;
  }
};

/// Observables of the current state. Forces are those of the last evaluation (positions at the
/// current time, velocities half a step earlier); kinetic quantities use current velocities.
struct Observables {
  double time = 0.0;
  double strain = 0.0;     ///< accumulated shear strain
  double shear_rate = 0.0; ///< gamma_dot(time)
  double volume = 0.0;
  StressSample stress; ///< contact and kinetic parts of sigma (common/ convention)
  /// The normal dashpots' part of stress.contact (Eq. 8 second term: the viscous stress in
  /// phase with the strain rate; with tension forbidden it includes the clipped force). The
  /// tangential dashpot (off by default) stays in the rest.
  Mat3 contact_dashpot = Mat3::Zero();
  std::size_t particles = 0;
  std::size_t contacts = 0;
  double coordination = 0.0;          ///< 2 contacts / particles
  double kinetic_translational = 0.0; ///< sum m |u|^2 / 2 (peculiar)
  double kinetic_rotational = 0.0;    ///< sum I |omega|^2 / 2
  double elastic_normal = 0.0;        ///< sum of the normal spring potential
  double elastic_tangential = 0.0;    ///< sum K_t |s|^2 / 2
  EnergyLedger ledger;
  std::uint64_t formed = 0; ///< contacts formed since the start
  std::uint64_t broken = 0; ///< contacts broken since the start

  double kinetic() const { return kinetic_translational + kinetic_rotational; }
  double elastic() const { return elastic_normal + elastic_tangential; }
  double energy() const { return kinetic() + elastic(); }
};

/// One current contact as the observers see it.
struct ContactSample {
  std::size_t i = 0, j = 0; ///< particle ids, i < j
  double birth_time = 0.0;
  Vec3 branch = Vec3::Zero();     ///< x_j - x_i (Lees–Edwards minimum image)
  Vec3 normal = Vec3::Zero();     ///< branch / |branch|
  double overlap = 0.0;           ///< R_i + R_j - |branch|
  double fn_spring = 0.0;         ///< normal spring force, repulsion positive (Eq. 8 first term)
  double fn_dashpot = 0.0;        ///< normal dashpot force -R_e v_r (Eq. 8 second term)
  double fn_total = 0.0;          ///< normal force used (spring + dashpot, clipped if no tension)
  Vec3 tangential = Vec3::Zero(); ///< tangential force on i from j
  Vec3 spring = Vec3::Zero();     ///< stored tangential spring
  Vec3 force = Vec3::Zero();      ///< total force on i from j: -fn_total normal + tangential
};

/// Hooks for contact events and samples; all default to doing nothing. Events are delivered
/// after each step in order of (i, j), so a given run reports them identically every time.
class ContactObserver {
public:
  virtual ~ContactObserver() = default;
  /// A contact formed at `time` (== birth_time: the first force evaluation with overlap).
  virtual void formed(std::size_t i, std::size_t j, double birth_time, double time) {
    (void)i, (void)j, (void)birth_time, (void)time;
  }
  /// A contact broke: the first evaluation without overlap; life span = time - birth_time.
  virtual void broken(std::size_t i, std::size_t j, double birth_time, double time) {
    (void)i, (void)j, (void)birth_time, (void)time;
  }
  /// A contact broke, with its state at the last evaluation in contact (its force and branch
  /// then: the stress that leaves with it). The engine calls this; by default it forwards to
  /// broken().
  virtual void broken_with_state(const ContactSample& last, double time) {
    broken(last.i, last.j, last.birth_time, time);
  }
  /// One contact of a sample (Simulation::sample_contacts).
  virtual void sample(const ContactSample& c) { (void)c; }
};

} // namespace enduring::dem
