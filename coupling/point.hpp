// The material-point driver: the age-spectrum law in simple shear v_x = gamma_dot(t) z
// (L = gamma_dot e_x (x) e_z) under a common/ schedule, producing the common/ stress series so
// validation compares it directly with a DEM run (`enduring point law.prm schedule.prm`).
#pragma once

#include "common/schedule.hpp"
#include "common/stress.hpp"
#include "coupling/law.hpp"

#include <string>
#include <vector>

namespace enduring::law {

/// Runs the law from an empty state. Each segment is cut into equal steps of at most dt, so
/// segment boundaries (a stop) fall on step ends; each step uses the exact mean shear rate of
/// the step (Schedule::integral) and perturb segments switch on the slow rates (Eqs. 24-25).
/// Returns the stress at t = 0 and after every step (contact part; kinetic part zero).
/// Throws InputError if the schedule does not drive the shear rate or dt is not > 0.
std::vector<StressSample> run_point(const Parameters& p, const Schedule& schedule, double dt);

/// `enduring point LAW.prm SCHEDULE.prm [-o point.h5]`: SCHEDULE.prm holds subsection Schedule
/// (common/params.hpp) and `set Time step = ...`. Writes the stress series with the resolved
/// inputs echoed as attributes. Returns the exit code (2 with one line on bad input).
int point_main(const std::vector<std::string>& args);

} // namespace enduring::law
