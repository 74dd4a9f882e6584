#include "validation/cases/calibration.hpp"

#include "validation/cases/branches.hpp"
#include "validation/cases/preshear.hpp"

#include <future>
#include <sstream>

namespace enduring::validation {

std::string calibrated_law(const CaseContext& ctx, const std::vector<std::string>& extra) {
  // The DEM inputs two at a time (the machine's two cores), as case 06 runs them.
  auto steady = std::async(std::launch::async, [&] { return steady_ensemble(ctx, true, false); });
  // Every run of case 06: each rate and seed (the paper tier's second seed gives the fit the
  // run-to-run scatter of the levels as data, not only the time-block errors).
  std::vector<std::string> files;
  for (int seed : relaxation_seeds(ctx.tier))
    for (double rate : relaxation_rates(ctx.tier))
      files.push_back(relaxation_rate_run(ctx, rate, seed).file);
  std::vector<std::string> args = {"fit", steady.get().linear};
  args.insert(args.end(), files.begin(), files.end());
  // The transient datum (docs/theory.md 10.6): case 08's oscillations from the shared pre-shear
  // (every period) fix the stiffness scales that the steady spectra measure only as ratios to
  // the unloading rates; the law's response is taken about the pre-shear's steady state.
  const Preshear pre = shared_preshear(ctx);
  for (const OscillationPlan& p : oscillation_plans())
    args.insert(args.end(), {"--oscillation", oscillation_run(ctx, pre, p).file});
  std::ostringstream rate;
  rate.precision(17);
  rate << pre.rate;
  args.insert(args.end(), {"--oscillation-rate", rate.str()});
  const std::string law_file = (ctx.work_dir / "law.prm").string();
  args.insert(args.end(), {"-o", law_file});
  args.insert(args.end(), extra.begin(), extra.end());
  run_enduring(args, 1, (ctx.work_dir / "fit.log").string());
  return law_file;
}

} // namespace enduring::validation
