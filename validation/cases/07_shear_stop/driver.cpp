// Case 07: the shear stop of Figs. 8-9 (README.md). Two replicas, one per MPI rank.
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

namespace {

struct StopMetrics {
  double shear_drop, normal_drop, drop_time, plateau_change, shear_drop_window, normal_drop_window;
};

StopMetrics analyse(const std::string& before_file, const std::string& after_file, double t_stop,
                    double t_end) {
  // Before: the last fifth of the pre-shear (times up to t_stop); after: the branch that stops,
  // its times shifted by t_stop.
  std::vector<StressSample> samples;
  for (const auto& x : read_stress_series(h5::File::open_read(before_file)))
    if (x.time < t_stop - 1e-9)
      samples.push_back(x);
  for (auto x : read_stress_series(h5::File::open_read(after_file))) {
    x.time += t_stop;
    samples.push_back(x);
  }
  auto mean_over = [&](double a, double b, auto value) {
    double s = 0.0;
    int n = 0;
    for (const auto& x : samples)
      if (x.time >= a && x.time < b)
        s += value(x), ++n;
    return s / n;
  };
  auto sxz = [](const StressSample& x) { return 0.5 * (x.total()(0, 2) + x.total()(2, 0)); };
  // The fast drop at the stop (the paper: "within about 0.2 time units") is measured from the
  // stress just before the stop, the mean over its last 0.1 time units; the steady state
  // fluctuates by 30% over a few time units, so the mean of the whole last fifth would mix
  // the drop with where the fluctuation happened to be (reported too, as *_window).
  const double before_a = 0.8 * t_stop, just_before = t_stop - 0.1;
  const double before = mean_over(just_before, t_stop, sxz);
  const double after = mean_over(t_stop + 0.5, t_end + 1e-9, sxz);
  StopMetrics m{};
  m.shear_drop = 1.0 - after / before;
  m.shear_drop_window = 1.0 - after / mean_over(before_a, t_stop, sxz);
  m.normal_drop = m.normal_drop_window = 0.0;
  for (int i = 0; i < 3; ++i) {
    auto sii = [i](const StressSample& x) { return x.total()(i, i); };
    const double a = mean_over(t_stop + 0.5, t_end + 1e-9, sii);
    m.normal_drop = std::max(m.normal_drop, 1.0 - a / mean_over(just_before, t_stop, sii));
    m.normal_drop_window =
        std::max(m.normal_drop_window, 1.0 - a / mean_over(before_a, t_stop, sii));
  }
  // The drop time: first sample after the stop within 10% of the drop from the plateau.
  m.drop_time = t_end - t_stop;
  for (const auto& x : samples)
    if (x.time >= t_stop && std::abs(sxz(x) - after) <= 0.1 * std::abs(before - after)) {
      m.drop_time = x.time - t_stop;
      break;
    }
  const double window_mean = mean_over(before_a, t_stop, sxz);
  double var = 0.0;
  int n = 0;
  for (const auto& x : samples)
    if (x.time >= before_a && x.time < t_stop)
      var += (sxz(x) - window_mean) * (sxz(x) - window_mean), ++n;
  const double fluctuation = std::sqrt(var / n);
  m.plateau_change = std::abs(mean_over(t_end - 1.0, t_end + 1e-9, sxz) -
                              mean_over(t_stop + 0.5, t_stop + 1.5, sxz)) /
                     fluctuation;
  return m;
}

} // namespace

CaseOutput run_shear_stop(const CaseContext& ctx) {
  // The stop branches from the end state of the tier's shared pre-shear (validation/cases/
  // shared/), which the other branched cases (08, 10) share.
  const Preshear pre = shared_preshear(ctx);
  const bool quick = ctx.tier == Tier::quick;
  const double t_stop = pre.duration, t_end = t_stop + (quick ? 3.0 : 5.0);
  const auto prm = ctx.work_dir / "stop.prm";
  std::ofstream(prm) << "subsection Particles\n  set Preparation = state\n  set State file = "
                     << state_list(pre) << "\nend\nsubsection Schedule\n  set Segments = "
                     << "stop(duration=" << t_end - t_stop << ")\nend\n"
                     << "subsection Output\n  set Sample interval = 0.01\n  set VTU = false\nend\n";
  const std::string out = (ctx.work_dir / "run.h5").string();
  run_enduring({"dem", prm.string(), "-o", out, "--quiet"}, pre.replicas,
               (ctx.work_dir / "dem.log").string());
  std::vector<double> shear, normal, time, plateau, shear_w, normal_w;
  for (int r = 0; r < 2; ++r) {
    const StopMetrics m =
        analyse(dem::replica_file(pre.run_file, r), dem::replica_file(out, r), t_stop, t_end);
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
  o.notes.push_back("Two replicas (MPI ranks) of " + std::string(quick ? "864" : "2048") +
                    " spheres, stopped after the shared pre-shear; values are replica means with "
                    "standard errors.");
  return o;
}

} // namespace enduring::validation
