// Case 07: the shear stop of Figs. 8-9 (README.md). Two replicas, one per MPI rank.
#include "validation/cases/branches.hpp"
#include "validation/cases/drivers.hpp"
#include "validation/cases/preshear.hpp"
#include "validation/cases/support.hpp"

#include "common/hdf5.hpp"
#include "common/stress.hpp"
#include "dem/run/ensemble.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>

namespace enduring::validation {

CaseOutput run_shear_stop(const CaseContext& ctx) {
  // The stop branches from the end state of the tier's shared pre-shear (validation/cases/
  // shared/), which the other branched cases (08, 10) share.
  const Preshear pre = shared_preshear(ctx);
  const bool quick = ctx.tier == Tier::quick;
  const double t_stop = pre.duration, t_end = t_stop + stop_duration(ctx.tier);
  const std::string out = shear_stop_run(ctx, pre).file;
  std::vector<double> shear, normal, time, plateau, shear_w, normal_w;
  for (int r = 0; r < 2; ++r) {
    const StopMetrics m = stop_metrics(
        joined_series(dem::replica_file(pre.run_file, r), dem::replica_file(out, r), t_stop),
        t_stop, t_end);
    shear.push_back(m.shear_drop);
    normal.push_back(m.normal_drop);
    time.push_back(m.drop_time);
    plateau.push_back(m.plateau_change);
    shear_w.push_back(m.shear_drop_window);
    normal_w.push_back(m.normal_drop_window);
  }
  CaseOutput o;
  o.values["shear_drop_fraction"] = replica_mean(shear);
  o.values["normal_drop_fraction"] = replica_mean(normal);
  o.values["drop_time"] = replica_mean(time);
  o.values["plateau_change"] = replica_mean(plateau);
  o.values["shear_drop_fraction_window"] = replica_mean(shear_w);
  o.values["normal_drop_fraction_window"] = replica_mean(normal_w);
  std::ofstream(ctx.work_dir / "stop_time.txt") << t_stop;
  std::ofstream(ctx.work_dir / "preshear_file.txt") << pre.run_file;
  std::ofstream(ctx.work_dir / "stop_file.txt") << out;
  o.notes.push_back("Two replicas (MPI ranks) of " + std::string(quick ? "864" : "2048") +
                    " spheres, stopped after the shared pre-shear; values are replica means with "
                    "standard errors.");
  return o;
}

} // namespace enduring::validation
