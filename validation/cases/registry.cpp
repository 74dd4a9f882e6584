// The validation suite, in order (issue #7). A case without a driver yet is listed with what
// it needs, and `enduring validate` reports it as skipped, saying why.
#include "validation/case.hpp"
#include "validation/cases/drivers.hpp"

namespace enduring::validation {

// Expected run times (seconds, idle 2-core machine, quick / paper) are measured, not guessed
// (2026-12-15): the quick figures are the fresh-clone quick run of docs/validation.md (idle), for
// the branched cases 07, 08, 10 this session's loaded run divided by the 3.9x that the same load
// cost cases 02 and 06 against that idle run; the DEM rates under them are 0.85 CPU s per time unit
// of an 864-sphere box (0.93 with age statistics), and for 1372 spheres, timed on 4-time-unit
// pieces from a sheared state, 1.35 (linear), 1.47 (linear, statistics) and 0.84 (Hertz,
// statistics) CPU s per time unit (the pieces ran on a loaded machine at 2.0 / 2.2 / 1.2, scaled by
// the 1.5x that the same load costs the 864-sphere runs). Paper tier (before 2026-12-24): pre-shear
// 2 x 375 time units on 2 ranks (case 07 runs it), case 02's ensembles 2 x 170 per model, case 06's
// slowest rate (405 time units) on one lane against the other four on the other, case 10's 16
// branches of 50, case 12's LAMMPS run at the quick tier's measured 8.8e6 particle-steps per second
// (3.4e8 in 39 s). Case 11 (the FEM): 1700 s in the paper tier's third run (2026-12-24, Zen 5 host,
// loaded; the whole tier took 3809 s there against the 2994 s these figures add up to).
const std::vector<CaseSpec>& registry() {
  static const std::vector<CaseSpec> list = {
      {"01_binary_collision", "binary collision time and restitution, linear and Hertz",
       "Sec. III, Eq. 8, Fig. 1 caption", 1, 1, run_binary_collision, ""},
      {"02_age_spectra", "steady-shear age spectra: short-age plateau, exponential tail",
       "Figs. 1-2, Eq. 6", 40, 400, run_age_spectra, ""},
      {"03_direction_maps", "contact direction maps of four age groups", "Figs. 3-6, Eq. 9", 1, 1,
       run_direction_maps, ""},
      {"04_life_spans", "life-span and age distributions related by Eq. 11", "Eqs. 10-11", 1, 1,
       run_life_spans, ""},
      {"05_formation_breakage", "formation and breakage rates equal in steady shear", "Fig. 7", 1,
       1, run_formation_breakage, ""},
      {"06_relaxation_time", "tau_g gamma_dot = c_s across shear rates", "Eq. 23", 40, 600,
       run_relaxation_time, ""},
      {"07_shear_stop", "fast stress drop then plateau after the shear stops", "Figs. 8-9", 140,
       540, run_shear_stop, ""},
      {"08_oscillatory_shear", "oscillatory shear: linear at T = 1e-3, loops at T = 1e-2",
       "Figs. 10-11", 25, 30, run_oscillatory_shear, ""},
      {"09_law_vs_dem", "the calibrated law predicts the stop and the oscillation", "Eqs. 12-25", 5,
       10, run_law_vs_dem, ""},
      {"10_slow_relaxation", "power-law versus logarithmic slow relaxation", "Eqs. 24-30", 95, 540,
       run_slow_relaxation, ""},
      {"11_couette_cell", "Couette torque relaxation, loops and shear band", "Sec. IV, ref. 14", 25,
       1700, run_couette_cell, ""},
      {"12_lammps_crosscheck", "effective friction, coordination and breakage rate vs LAMMPS",
       "Sec. III", 40, 270, lammps_available() ? run_lammps_crosscheck : nullptr,
       "Debian's LAMMPS (apt-get install lammps): `lmp` (or $ENDURING_LAMMPS) not found"},
  };
  return list;
}

} // namespace enduring::validation
