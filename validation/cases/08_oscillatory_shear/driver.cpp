// Case 08: oscillatory shear from a sheared state (Figs. 10-11; README.md). Each period is a
// branch of the shared pre-shear (two replicas); each whole cycle after the first is one
// lock-in measurement, and the cycles of both replicas give means and standard errors.
#include "validation/cases/branches.hpp"
#include "validation/cases/drivers.hpp"
#include "validation/cases/preshear.hpp"
#include "validation/cases/support.hpp"

#include "common/hdf5.hpp"
#include "common/stress.hpp"
#include "dem/run/ensemble.hpp"

#include <Eigen/Dense>

#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

namespace enduring::validation {

CaseOutput run_oscillatory_shear(const CaseContext& ctx) {
  const Preshear pre = shared_preshear(ctx);
  const double g0 = oscillation_amplitude;
  const double pi = 3.14159265358979323846;
  CaseOutput o;
  std::ofstream table(ctx.work_dir / "lock_in.txt");
  table << "# period cycles gamma_0 G' G'_err G'' G''_err lag lag_err W W_err\n";
  std::map<double, std::vector<Cycle>> all;
  for (const OscillationPlan& p : oscillation_plans()) {
    const std::string tag = period_tag(p.period);
    const std::string out = oscillation_run(ctx, pre, p).file;
    std::ofstream(ctx.work_dir / ("osc_" + tag + ".run")) << out << "\n";
    std::vector<Cycle> cs;
    for (int r = 0; r < pre.replicas; ++r) {
      const std::string file = dem::replica_file(out, r);
      for (const Cycle& c :
           lock_in(read_stress_series(h5::File::open_read(file)), 0.0, p.period, g0, p.cycles))
        cs.push_back(c);
    }
    all[p.period] = cs;
    const Measurement gs = mean_of(cs, &Cycle::g_storage), gl = mean_of(cs, &Cycle::g_loss),
                      lag = mean_of(cs, &Cycle::lag), W = mean_of(cs, &Cycle::dissipated);
    o.values["lag_T" + tag] = lag;
    o.values["storage_modulus_T" + tag] = gs;
    o.values["loss_modulus_T" + tag] = gl;
    o.values["dissipated_per_cycle_T" + tag] = W;
    table << p.period << " " << cs.size() << " " << g0 * p.period / (2 * pi) << " " << gs.value
          << " " << gs.error << " " << gl.value << " " << gl.error << " " << lag.value << " "
          << lag.error << " " << W.value << " " << W.error << "\n";
  }
  // The paper's contrast between T = 1e-3 and 1e-2, and the decay of the stress peaks at 1e-2
  // (the background relaxing while the material is oscillated, Fig. 11).
  const Measurement l3 = o.values["lag_T0.001"], l2 = o.values["lag_T0.01"];
  o.values["lag_increase_1e-3_to_1e-2_in_sigma"] = {
      (l2.value - l3.value) / std::hypot(l2.error, l3.error), 0.0};
  const Measurement loss2 = o.values["loss_modulus_T0.01"];
  o.values["loss_T1e-2_in_sigma"] = {loss2.value / loss2.error, 0.0};
  const Measurement slope = mean_of(all[1e-2], &Cycle::slope);
  o.values["peak_decay_rate_T1e-2_in_sigma"] = {-slope.value / slope.error, 0.0};
  o.values["background_slope_T1e-2"] = slope;
  o.notes.push_back("Branches of the shared pre-shear (" + std::to_string(pre.replicas) +
                    " replicas, " + period_tag(pre.duration) +
                    " time units at 0.1); per period, each whole cycle after the first is one "
                    "lock-in measurement; means and standard errors over the cycles of both "
                    "replicas (cycles are treated as independent).");
  return o;
}

} // namespace enduring::validation
