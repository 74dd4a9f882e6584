// The law calibrated on the validation suite's DEM runs (cases 09 and 11 use it).
#pragma once

#include "validation/cases/support.hpp"

#include <string>
#include <vector>

namespace enduring::validation {

// ---- the calibrated law (cases 09 and 11) ---------------------------------------------------
/// `enduring fit` on case 02's linear ensemble (gamma_dot = 0.1) and case 06's runs at every
/// shear rate, with case 08's oscillation branches of the shared pre-shear (every period) as
/// the transient datum that fixes the stiffness scales (`--oscillation`, docs/theory.md 10.6),
/// plus `extra` options; writes WORK/law.prm and the fit report WORK/fit.log and returns the
/// law.prm path. Runs the DEM inputs first if no other case has.
std::string calibrated_law(const CaseContext& ctx, const std::vector<std::string>& extra = {});

} // namespace enduring::validation
