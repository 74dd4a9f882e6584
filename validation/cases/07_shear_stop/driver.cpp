// Case 07: the shear stop of Figs. 8-9 (README.md). Two replicas, one per MPI rank.
#include "validation/cases/drivers.hpp"
#include "validation/cases/support.hpp"

#include "common/hdf5.hpp"
#include "common/stress.hpp"
#include "dem/run/ensemble.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>

namespace enduring::validation {

namespace {

struct StopMetrics {
  double shear_drop, normal_drop, drop_time, plateau_change;
};

StopMetrics analyse(const std::string& file, double t_stop, double t_end) {
  const h5::File f = h5::File::open_read(file);
  const auto samples = read_stress_series(f);
  auto mean_over = [&](double a, double b, auto value) {
    double s = 0.0;
    int n = 0;
    for (const auto& x : samples)
      if (x.time >= a && x.time < b)
        s += value(x), ++n;
    return s / n;
  };
  auto sxz = [](const StressSample& x) { return 0.5 * (x.total()(0, 2) + x.total()(2, 0)); };
  const double before_a = 0.8 * t_stop;
  const double before = mean_over(before_a, t_stop, sxz);
  const double after = mean_over(t_stop + 0.5, t_end + 1e-9, sxz);
  StopMetrics m{};
  m.shear_drop = 1.0 - after / before;
  m.normal_drop = 0.0;
  for (int i = 0; i < 3; ++i) {
    auto sii = [i](const StressSample& x) { return x.total()(i, i); };
    m.normal_drop = std::max(m.normal_drop, 1.0 - mean_over(t_stop + 0.5, t_end + 1e-9, sii) /
                                                      mean_over(before_a, t_stop, sii));
  }
  // The drop time: first sample after the stop within 10% of the drop from the plateau.
  m.drop_time = t_end - t_stop;
  for (const auto& x : samples)
    if (x.time >= t_stop && std::abs(sxz(x) - after) <= 0.1 * std::abs(before - after)) {
      m.drop_time = x.time - t_stop;
      break;
    }
  double var = 0.0;
  int n = 0;
  for (const auto& x : samples)
    if (x.time >= before_a && x.time < t_stop)
      var += (sxz(x) - before) * (sxz(x) - before), ++n;
  const double fluctuation = std::sqrt(var / n);
  m.plateau_change = std::abs(mean_over(t_end - 1.0, t_end + 1e-9, sxz) -
                              mean_over(t_stop + 0.5, t_stop + 1.5, sxz)) /
                     fluctuation;
  return m;
}

} // namespace

CaseOutput run_shear_stop(const CaseContext& ctx) {
  const bool quick = ctx.tier == Tier::quick;
  const auto prm = ctx.case_dir / (quick ? "quick.prm" : "paper.prm");
  const double t_stop = quick ? 30.0 : 300.0, t_end = quick ? 33.0 : 305.0;
  const std::string out = (ctx.work_dir / "run.h5").string();
  run_enduring({"dem", prm.string(), "-o", out, "--quiet"}, 2, (ctx.work_dir / "dem.log").string());
  std::vector<double> shear, normal, time, plateau;
  for (int r = 0; r < 2; ++r) {
    const StopMetrics m = analyse(dem::replica_file(out, r), t_stop, t_end);
    shear.push_back(m.shear_drop);
    normal.push_back(m.normal_drop);
    time.push_back(m.drop_time);
    plateau.push_back(m.plateau_change);
  }
  CaseOutput o;
  o.values["shear_drop_fraction"] = replica_mean(shear);
  o.values["normal_drop_fraction"] = replica_mean(normal);
  o.values["drop_time"] = replica_mean(time);
  o.values["plateau_change"] = replica_mean(plateau);
  std::ofstream(ctx.work_dir / "stop_time.txt") << t_stop;
  o.notes.push_back("Two replicas (MPI ranks) of " + std::string(quick ? "864" : "4000") +
                    " spheres; values are replica means with standard errors.");
  return o;
}

} // namespace enduring::validation
