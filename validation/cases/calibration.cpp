#include "validation/cases/calibration.hpp"

#include "validation/cases/branches.hpp"

#include <future>

namespace enduring::validation {

std::string calibrated_law(const CaseContext& ctx, const std::vector<std::string>& extra) {
  // The DEM inputs two at a time (the machine's two cores), as case 06 runs them.
  auto steady = std::async(std::launch::async, [&] { return steady_ensemble(ctx, true, false); });
  const std::vector<double> rates = relaxation_rates(ctx.tier);
  std::vector<std::string> files(rates.size());
  for (std::size_t i = 0; i < rates.size(); ++i)
    files[i] = relaxation_rate_run(ctx, rates[i]).file;
  std::vector<std::string> args = {"fit", steady.get().linear};
  args.insert(args.end(), files.begin(), files.end());
  const std::string law_file = (ctx.work_dir / "law.prm").string();
  args.insert(args.end(), {"-o", law_file});
  args.insert(args.end(), extra.begin(), extra.end());
  run_enduring(args, 1, (ctx.work_dir / "fit.log").string());
  return law_file;
}

} // namespace enduring::validation
