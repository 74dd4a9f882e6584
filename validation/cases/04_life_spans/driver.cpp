// Case 04: the life-span and age distributions related by Eq. 11 in its integrated form,
// P_g(a)/P_g(0) = 1 - F_L(a) (README.md), on both models' shared steady-shear ensembles.
#include "validation/cases/drivers.hpp"
#include "validation/cases/support.hpp"

#include "common/hdf5.hpp"

#include <cmath>
#include <fstream>

namespace enduring::validation {

namespace {

/// chi^2 of eq11_TAG/difference (measured - predicted, jackknife errors) over the bins inside
/// [lo, hi) that hold data, as the Wilson-Hilferty z.
Measurement eq11_z(const std::string& file, const std::string& tag, double lo, double hi,
                   int* bins) {
  const h5::File f = h5::File::open_read(file);
  const auto edges = f.read<double>("age_statistics/pg_" + tag + "/edges");
  const Series d = read_dataset(file, "eq11_" + tag + "/difference");
  const Series m = read_dataset(file, "eq11_" + tag + "/measured");
  double chi2 = 0;
  int n = 0;
  for (std::size_t k = 0; k < d.value.size(); ++k)
    if (edges[k] >= lo && edges[k + 1] <= hi * (1 + 1e-12) && d.error[k] > 0 && m.value[k] > 0) {
      chi2 += std::pow(d.value[k] / d.error[k], 2);
      ++n;
    }
  *bins = n;
  return {chi2_z(chi2, n), 0};
}

} // namespace

CaseOutput run_life_spans(const CaseContext& ctx) {
  const SteadyEnsemble ens = steady_ensemble(ctx, true, true);
  CaseOutput o;
  o.notes = ens.notes;
  for (const auto& [model, file] : {std::pair{"linear", ens.linear}, {"hertz", ens.hertz}}) {
    const std::string m = model;
    int bins = 0;
    o.values["eq11_long_z_" + m] = eq11_z(file, "linear", 0.0, 15.0, &bins);
    o.values["eq11_long_bins_" + m] = {double(bins), 0};
    // Short ages from 1e-3 (ten time steps: the step lattice of recorded ages is fine against
    // the bins) to 1.
    o.values["eq11_short_z_" + m] = eq11_z(file, "log", 1e-3, 1.0, &bins);
    o.values["eq11_short_bins_" + m] = {double(bins), 0};
    const Series pg0 = read_dataset(file, "eq11/pg0"),
                 pred = read_dataset(file, "eq11/pg0_predicted");
    const double r = pg0.value[0] / pred.value[0];
    o.values["pg0_ratio_" + m] = {
        r, r * std::hypot(pg0.error[0] / pg0.value[0], pred.error[0] / pred.value[0])};
    const Series life = read_dataset(file, "eq11/mean_life");
    o.values["mean_life_" + m] = {life.value[0], life.error[0]};
  }
  std::ofstream(ctx.work_dir / "runs.txt")
      << "linear " << ens.linear << "\nhertz " << ens.hertz << "\n";
  o.notes.push_back("P_g(0) = 1/<L> from the life spans normalises the measured side; the "
                    "ratio pg0_ratio compares P_g sampled below the first log edge with it.");
  return o;
}

} // namespace enduring::validation
