// The validation suite, in order (issue #7). A case without a driver yet is listed with what
// it needs, and `enduring validate` reports it as skipped, saying why.
#include "validation/case.hpp"
#include "validation/cases/drivers.hpp"

namespace enduring::validation {

const std::vector<CaseSpec>& registry() {
  static const std::vector<CaseSpec> list = {
      {"01_binary_collision", "binary collision time and restitution, linear and Hertz",
       "Sec. III, Eq. 8, Fig. 1 caption", 10, 10, run_binary_collision, ""},
      {"02_age_spectra", "steady-shear age spectra: short-age plateau, exponential tail",
       "Figs. 1-2, Eq. 6", 110, 1100, run_age_spectra, ""},
      {"03_direction_maps", "contact direction maps of four age groups", "Figs. 3-6, Eq. 9", 5, 5,
       run_direction_maps, ""},
      {"04_life_spans", "life-span and age distributions related by Eq. 11", "Eqs. 10-11", 5, 5,
       run_life_spans, ""},
      {"05_formation_breakage", "formation and breakage rates equal in steady shear", "Fig. 7", 5,
       5, run_formation_breakage, ""},
      {"06_relaxation_time", "tau_g gamma_dot = c_s across shear rates", "Eq. 23", 120, 1600,
       run_relaxation_time, ""},
      {"07_shear_stop", "fast stress drop then plateau after the shear stops", "Figs. 8-9", 120,
       3600, run_shear_stop, ""},
      {"08_oscillatory_shear", "oscillatory shear: linear at T = 1e-3, loops at T = 1e-2",
       "Figs. 10-11", 150, 2400, run_oscillatory_shear, ""},
      {"09_law_vs_dem", "the calibrated law predicts the stop and the oscillation", "Eqs. 12-25",
       30, 60, run_law_vs_dem, ""},
      {"10_slow_relaxation", "power-law versus logarithmic slow relaxation", "Eqs. 24-30", 200,
       3000, run_slow_relaxation, ""},
      {"11_couette_cell", "Couette torque relaxation, loops and shear band", "Sec. IV, ref. 14",
       180, 600, run_couette_cell, ""},
      {"12_lammps_crosscheck", "effective friction, coordination and breakage rate vs LAMMPS",
       "Sec. III", 60, 400, lammps_available() ? run_lammps_crosscheck : nullptr,
       "Debian's LAMMPS (apt-get install lammps): `lmp` (or $ENDURING_LAMMPS) not found"},
  };
  return list;
}

} // namespace enduring::validation
