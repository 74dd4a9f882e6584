#include "validation/cases/preshear.hpp"
#include "validation/cases/support.hpp"

#include "dem/run/ensemble.hpp"
#include "dem/run/state.hpp"

namespace enduring::validation {

Preshear shared_preshear(const CaseContext& ctx) {
  const std::string tier = to_string(ctx.tier);
  const auto prm = ctx.case_dir.parent_path() / "shared" / ("preshear_" + tier + ".prm");
  Preshear p;
  // One run per tier, cached and locked like the other shared runs (support.hpp).
  p.run_file = shared_dem_run(ctx, "preshear_" + tier, prm, p.replicas).file;
  for (int r = 0; r < p.replicas; ++r)
    p.states.push_back(dem::state_file(dem::replica_file(p.run_file, r), 0));
  p.duration = ctx.tier == Tier::quick ? 30.0 : 300.0;
  p.rate = 0.1;
  return p;
}

std::string state_list(const Preshear& p) {
  std::string s;
  for (const auto& f : p.states)
    s += (s.empty() ? "" : ",") + f;
  return s;
}

} // namespace enduring::validation
