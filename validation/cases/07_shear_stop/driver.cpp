// Case 07: the shear stop of Figs. 8-9 (README.md). Every state of the shared pre-shear (each
// replica at several times >= 10 tau_g apart) is stopped in its own branch (one MPI rank each),
// so the ensemble averages over starting states.
#include "validation/cases/branches.hpp"
#include "validation/cases/drivers.hpp"
#include "validation/cases/preshear.hpp"
#include "validation/cases/support.hpp"

#include <cmath>
#include <fstream>
#include <sstream>

namespace enduring::validation {

CaseOutput run_shear_stop(const CaseContext& ctx) {
  const Preshear pre = shared_preshear(ctx);
  const double duration = stop_duration(ctx.tier), window = stop_window(ctx.tier);
  const std::string out = shear_stop_run(ctx, pre).file;
  const int n = pre.size();
  // Each branch's history with the stop at t = 0, from the steady window before it.
  std::vector<std::vector<StressSample>> h;
  for (int b = 0; b < n; ++b)
    h.push_back(branch_history(pre, out, b, window + 0.5));
  // The drops and the drop time of the ensemble-mean history (the paper's Figs. 8-9 are one
  // history; the mean over branches is its estimate), with delete-one-branch jackknife errors:
  // they carry the spread between starting states. A ratio of means, not a mean of ratios: a
  // branch that starts in a low-stress excursion does not dominate.
  auto of_mean = [&](double StopMetrics::*field) {
    return branch_jackknife(n, [&](const std::vector<bool>& use) {
      return stop_metrics(mean_history(h, use), 0.0, duration, window).*field;
    });
  };
  CaseOutput o;
  o.values["shear_drop_fraction"] = of_mean(&StopMetrics::shear_drop);
  o.values["normal_drop_fraction"] = of_mean(&StopMetrics::normal_drop);
  o.values["drop_time"] = of_mean(&StopMetrics::drop_time);
  o.values["shear_drop_fraction_window"] = of_mean(&StopMetrics::shear_drop_window);
  o.values["normal_drop_fraction_window"] = of_mean(&StopMetrics::normal_drop_window);
  // The plateau against the fluctuations of one system's steady state (the paper's comparison):
  // per branch, then the mean over branches and its standard error. The per-branch drops show
  // the state-to-state spread.
  std::vector<double> plateau, drops;
  std::ofstream per(ctx.work_dir / "branches.txt");
  per << "# branch replica state_time shear_drop normal_drop drop_time plateau_change "
         "sigma_xz_before\n";
  for (int b = 0; b < n; ++b) {
    const StopMetrics m = stop_metrics(h[std::size_t(b)], 0.0, duration, window);
    plateau.push_back(m.plateau_change);
    drops.push_back(m.shear_drop);
    double before = 0;
    int k = 0;
    for (const auto& x : h[std::size_t(b)])
      if (x.time >= -0.1 && x.time < 0.0)
        before += 0.5 * (x.total()(0, 2) + x.total()(2, 0)), ++k;
    per << b << " " << pre.branches[std::size_t(b)].replica << " "
        << pre.branches[std::size_t(b)].time << " " << m.shear_drop << " " << m.normal_drop << " "
        << m.drop_time << " " << m.plateau_change << " " << before / k << "\n";
  }
  o.values["plateau_change"] = replica_mean(plateau);
  o.values["shear_drop_fraction_branch_mean"] = replica_mean(drops);
  double sd = 0;
  for (double d : drops)
    sd += std::pow(d - o.values["shear_drop_fraction_branch_mean"].value, 2) / (n - 1);
  o.values["shear_drop_fraction_branch_spread"] = {std::sqrt(sd), 0.0};
  // The figure's data: the mean history and each branch's sigma_xz.
  const auto mean = mean_history(h);
  std::vector<std::vector<double>> rows;
  std::string header = "t,sxz,sxx,syy,szz";
  for (int b = 0; b < n; ++b)
    header += ",sxz_" + std::to_string(b);
  for (std::size_t i = 0; i < mean.size(); ++i) {
    const Mat3 m = mean[i].total();
    std::vector<double> row{mean[i].time, 0.5 * (m(0, 2) + m(2, 0)), m(0, 0), m(1, 1), m(2, 2)};
    for (int b = 0; b < n; ++b) {
      // Same alignment as mean_history: from the end of the before part.
      const auto& hb = h[std::size_t(b)];
      std::size_t first = 0;
      while (first < hb.size() && hb[first].time < -1e-9)
        ++first;
      std::size_t nb = 0;
      while (nb < mean.size() && mean[nb].time < -1e-9)
        ++nb;
      const Mat3 x = hb[first - nb + i].total();
      row.push_back(0.5 * (x(0, 2) + x(2, 0)));
    }
    rows.push_back(row);
  }
  write_csv(ctx.work_dir / "history.csv", header, rows);
  std::ostringstream note;
  note << n << " branches (" << pre.replicas << " pre-shear replicas, MPI ranks, each stopped at "
       << n / pre.replicas << " times >= 10 tau_g apart, the last at t = " << pre.duration
       << "); drops and drop time of the branch-mean history with delete-one-branch jackknife "
          "errors (they include the spread between starting states); plateau change: branch "
          "mean and standard error. Per branch: branches.txt.";
  o.notes.push_back(note.str());
  return o;
}

} // namespace enduring::validation
