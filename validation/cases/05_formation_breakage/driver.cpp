// Case 05: contact formation and breakage rates per particle (Fig. 7) (README.md), on both
// models' shared steady-shear ensembles.
#include "validation/cases/drivers.hpp"
#include "validation/cases/support.hpp"

#include "common/hdf5.hpp"
#include "dem/stats/rate_balance.hpp"

#include <cmath>
#include <fstream>

namespace enduring::validation {

Measurement rate_difference(const std::string& file) {
  const h5::File f = h5::File::open_read(file);
  const auto g = f.open_group("age_statistics");
  const auto b = dem::stats::rate_balance(
      f.read<double>("series/time"), f.read<double>("series/formation_rate"),
      f.read<double>("series/breakage_rate"), g.attr_double("window_start"),
      g.attr_double("window_end"), int(g.attr_int("blocks")));
  return {b.difference.value, b.difference.error};
}

CaseOutput run_formation_breakage(const CaseContext& ctx) {
  const SteadyEnsemble ens = steady_ensemble(ctx, true, true);
  CaseOutput o;
  o.notes = ens.notes;
  for (const auto& [model, file] : {std::pair{"linear", ens.linear}, {"hertz", ens.hertz}}) {
    const std::string m = model;
    const h5::File f = h5::File::open_read(file);
    const auto t = f.read<double>("series/time");
    const auto form = f.read<double>("series/formation_rate");
    const auto brk = f.read<double>("series/breakage_rate");
    const double t0 = f.open_group("age_statistics").attr_double("window_start");
    const double t1 = f.open_group("age_statistics").attr_double("window_end");
    const int blocks = int(f.open_group("age_statistics").attr_int("blocks"));
    const auto b = dem::stats::rate_balance(t, form, brk, t0, t1, blocks);
    o.values["formation_rate_" + m] = {b.formation.value, b.formation.error};
    o.values["breakage_rate_" + m] = {b.breakage.value, b.breakage.error};
    o.values["rate_difference_" + m] = {b.difference.value, b.difference.error};
    o.values["rate_correlation_" + m] = {b.correlation.value, b.correlation.error};
    o.values["rate_correlation_z_" + m] = {b.correlation.value / b.correlation.error, 0};
    // The same rates averaged over one time unit (>> t_c and the free-flight time): the
    // paper's "fluctuations follow each other closely" on the macroscopic time scale.
    std::vector<double> tc, fc, bc;
    double acc_f = 0, acc_b = 0, acc_t = 0, start = t0;
    for (std::size_t i = 1; i < t.size(); ++i) {
      if (t[i - 1] < t0 || t[i] > t1 + 1e-9)
        continue;
      const double dt = t[i] - t[i - 1];
      acc_f += form[i] * dt;
      acc_b += brk[i] * dt;
      acc_t += dt;
      if (t[i] >= start + 1.0 - 1e-9) {
        tc.push_back(t[i]);
        fc.push_back(acc_f / acc_t);
        bc.push_back(acc_b / acc_t);
        acc_f = acc_b = acc_t = 0;
        start = t[i];
      }
    }
    const auto c = dem::stats::rate_balance(tc, fc, bc, t0, t1, blocks);
    o.values["rate_correlation_1tu_" + m] = {c.correlation.value, c.correlation.error};
  }
  std::ofstream(ctx.work_dir / "runs.txt")
      << "linear " << ens.linear << "\nhertz " << ens.hertz << "\n";
  o.notes.push_back("Rates per particle, 2 x events / (N dt), over the statistics window; "
                    "errors from its time blocks (dem/stats/rate_balance).");
  return o;
}

} // namespace enduring::validation
