// The shared pre-shear: the cases that start from a sheared state (07 shear stop, 08
// oscillatory shear, 10 slow relaxation) branch from the end states of one steady-shear
// ensemble per tier (validation/cases/shared/preshear_TIER.prm, two replicas), a shared run of
// support.hpp: run once, reused while its input, the program and the tier are unchanged, and
// locked so that concurrent cases (validate --jobs) wait for the one that runs it.
#pragma once

#include "validation/case.hpp"

#include <string>
#include <vector>

namespace enduring::validation {

struct Preshear {
  std::string run_file;            ///< the merged ensemble run file
  std::vector<std::string> states; ///< one end state per replica (the Particles/State file list)
  double duration = 0.0;           ///< time sheared
  double rate = 0.0;               ///< its shear rate
  int replicas = 2;
};

Preshear shared_preshear(const CaseContext& ctx);

/// "a,b" from {a, b}: the Particles/State file entry of a branch.
std::string state_list(const Preshear& p);

} // namespace enduring::validation
