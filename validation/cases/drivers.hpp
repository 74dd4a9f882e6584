// The case drivers, one per folder of validation/cases/.
#pragma once

#include "validation/case.hpp"

namespace enduring::validation {

CaseOutput run_binary_collision(const CaseContext& ctx);
CaseOutput run_shear_stop(const CaseContext& ctx);
CaseOutput run_oscillatory_shear(const CaseContext& ctx);
CaseOutput run_slow_relaxation(const CaseContext& ctx);
CaseOutput run_age_spectra(const CaseContext& ctx);
CaseOutput run_direction_maps(const CaseContext& ctx);
CaseOutput run_life_spans(const CaseContext& ctx);
CaseOutput run_formation_breakage(const CaseContext& ctx);
CaseOutput run_relaxation_time(const CaseContext& ctx);
CaseOutput run_lammps_crosscheck(const CaseContext& ctx);
CaseOutput run_law_vs_dem(const CaseContext& ctx);
CaseOutput run_couette_cell(const CaseContext& ctx);
/// Whether Debian's LAMMPS (`lmp`, or $ENDURING_LAMMPS) can be started (case 12).
bool lammps_available();

// The analyses the ctest smoke suite applies to one small steady-shear run file (the first
// direction age group must be all ages):
/// Case 02: chi^2 z of the exponential fit of P_g on ages 2..15 (NaN without a tail).
Measurement tail_exponential_z(const std::string& file);
/// Case 03: (all-age density at the stagnation points - at principal compression) / its error.
Measurement stagnation_minus_compression_z(const std::string& file);
/// Case 05: formation - breakage rate per particle over the window, with its error.
Measurement rate_difference(const std::string& file);

} // namespace enduring::validation
