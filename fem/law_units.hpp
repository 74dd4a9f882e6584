// The one place where the materials' parameters change units (issue #6, "Units"): the
// age-spectrum law's (coupling/law.hpp) and the built-in Maxwell material's, between the code's
// nondimensional units (the DEM's: particle mass m = 1, radius R = 1, K_n = 2e5, the law's
// time unit) and SI, through common/units.hpp's SIScale (particle radius, solid density, time
// unit). Every dimensional field of law::Parameters has its dimension in law_units.cpp's table;
// the dimensionless ones (c_s, c_S, c_p, c_f, the fabric, k_t/k_n, beta) pass unchanged.
//
// Dimensions (n: contacts per volume; a cohort's stress is n times its per-contact stress, so a
// per-contact stress, like <f r>, is a stress over a number density: an energy):
//   age-partition edges                    time
//   population and stress rates            1 / time
//   minimum shear rate                     1 / time
//   stiffness scales (G_k or k_n d^2)      energy          (d<f r>/dt = G : D per contact)
//   collisional pressure rates q_k         energy          (per contact, times gamma_dot_eq)
//   formation rate at rest nu_0            n / time
//   formation coefficient nu_1             n time^(beta-1) (nu = nu_0 + nu_1 gamma_dot^beta)
//   onset stress                           energy time     (per new contact per gamma_dot_eq)
// The law is invariant under this scaling: the SI law at the SI velocity gradient and time
// step gives the SI stress (tests/fem/test_law_units.cpp checks it at a point and in the cell).
#pragma once

#include "common/units.hpp"
#include "coupling/law.hpp"
#include "fem/maxwell.hpp"

namespace enduring::fem {

enum class UnitDirection {
  to_si,  ///< code (nondimensional) values -> SI values
  to_code ///< SI values -> code values
};

/// The law's parameters converted field by field (dimensions above).
law::Parameters convert_law(const law::Parameters& p, const units::SIScale& scale,
                            UnitDirection direction);
/// A law state's cohorts (number density, ages, stress) and time converted, for initial states
/// given in one system and run in the other.
law::State convert_law_state(const law::State& s, const units::SIScale& scale,
                             UnitDirection direction);
/// The Maxwell material's G (stress), tau (time) and gamma_0 (rate); c_s is dimensionless.
MaxwellParameters convert_maxwell(const MaxwellParameters& m, const units::SIScale& scale,
                                  UnitDirection direction);

} // namespace enduring::fem
