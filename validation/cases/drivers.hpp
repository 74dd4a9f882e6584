// The case drivers, one per folder of validation/cases/.
#pragma once

#include "validation/case.hpp"

namespace enduring::validation {

CaseOutput run_binary_collision(const CaseContext& ctx);
CaseOutput run_shear_stop(const CaseContext& ctx);

} // namespace enduring::validation
