// Case 02: the steady-shear age spectra of Figs. 1-2 for p = 1 and p = 3/2 (README.md).
#include "validation/cases/drivers.hpp"
#include "validation/cases/support.hpp"

#include "common/hdf5.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>

namespace enduring::validation {

namespace {

/// Where P_g's plateau ends, on the log age axis of Fig. 1: by Eq. 11, -dP_g/d ln a =
/// P_g(0) a P_L(a), so P_g falls fastest where a P_L(a) peaks among the short ages. The peak
/// is located by a parabola through the largest bin of a P_L on [1e-3, 0.3] and its two
/// neighbours (in ln a); its error is the jackknife over time blocks.
Measurement plateau_end(const std::string& file) {
  const h5::File f = h5::File::open_read(file);
  const auto edges = f.read<double>("age_statistics/pg_log/edges");
  const RawBlocks raw = read_raw_blocks(file, {"pl_log"});
  const std::size_t n = raw.sizes[0];
  auto peak = [&](const std::vector<double>& s) {
    std::vector<double> x(n), y(n);
    for (std::size_t k = 0; k < n; ++k) {
      const double a = std::sqrt(edges[k] * edges[k + 1]);
      x[k] = std::log(a);
      y[k] = s[raw.offsets[0] + k] * a / (edges[k + 1] - edges[k]);
    }
    std::size_t best = 0;
    for (std::size_t k = 1; k + 1 < n; ++k)
      if (edges[k] >= 1e-3 && edges[k + 1] <= 0.3 && (best == 0 || y[k] > y[best]))
        best = k;
    const double y0 = y[best - 1], y1 = y[best], y2 = y[best + 1], h = x[best + 1] - x[best];
    const double den = y0 - 2 * y1 + y2;
    const double shift = den < 0 ? 0.5 * h * (y0 - y2) / den : 0.0;
    return std::exp(x[best] + std::clamp(shift, -h, h));
  };
  return jackknife(raw.blocks, peak);
}

struct Spectrum {
  std::vector<double> edges, p, e;
};
Spectrum spectrum(const std::string& file, const std::string& tag) {
  const h5::File f = h5::File::open_read(file);
  Spectrum s;
  s.edges = f.read<double>("age_statistics/pg_" + tag + "/edges");
  const Series d = read_dataset(file, "pg_" + tag + "/density");
  s.p = d.value;
  s.e = d.error;
  return s;
}

/// chi^2 of the difference of two spectra on the bins inside [lo, hi) where both have data.
Measurement difference_z(const Spectrum& a, const Spectrum& b, double lo, double hi, int* dof) {
  double chi2 = 0;
  int n = 0;
  for (std::size_t k = 0; k < a.p.size(); ++k)
    if (a.edges[k] >= lo && a.edges[k + 1] <= hi * (1 + 1e-12) && a.e[k] > 0 && b.e[k] > 0) {
      chi2 += std::pow(a.p[k] - b.p[k], 2) / (a.e[k] * a.e[k] + b.e[k] * b.e[k]);
      ++n;
    }
  *dof = n;
  return {chi2_z(chi2, n), 0};
}

/// Exponential fit of the long-age tail, ln P_g = c - a/tau on the linear bins in [2, 15).
LineFit tail_fit(const Spectrum& s) {
  std::vector<double> x, y, w;
  for (std::size_t k = 0; k < s.p.size(); ++k)
    if (s.edges[k] >= 2.0 && s.edges[k + 1] <= 15.0 + 1e-9 && s.p[k] > 0 && s.e[k] > 0) {
      x.push_back(0.5 * (s.edges[k] + s.edges[k + 1]));
      y.push_back(std::log(s.p[k]));
      w.push_back(s.e[k] / s.p[k]);
    }
  return fit_line(x, y, w);
}

} // namespace

Measurement tail_exponential_z(const std::string& file) {
  const LineFit t = tail_fit(spectrum(file, "linear"));
  return {t.dof > 0 ? chi2_z(t.chi2, t.dof) : NAN, 0};
}

CaseOutput run_age_spectra(const CaseContext& ctx) {
  const SteadyEnsemble ens = steady_ensemble(ctx, true, true);
  CaseOutput o;
  o.notes = ens.notes;
  const double tc_lin = linear_collision_time(), tc_hz = hertz_collision_time(0.2);
  o.values["t_c_linear"] = {tc_lin, 0};
  o.values["t_c_hertz_v0.2"] = {tc_hz, 0};

  const Measurement end_lin = plateau_end(ens.linear), end_hz = plateau_end(ens.hertz);
  o.values["plateau_end_linear"] = end_lin;
  o.values["plateau_end_hertz"] = end_hz;
  auto log_ratio = [](const Measurement& m, double ref) {
    return Measurement{std::log10(m.value / ref), m.error / (m.value * std::log(10.0))};
  };
  o.values["plateau_end_log10_ratio_linear"] = log_ratio(end_lin, tc_lin);
  o.values["plateau_end_log10_ratio_hertz"] = log_ratio(end_hz, tc_hz);
  o.values["plateau_end_hertz_vs_paper_estimate_2.3e-2"] = {end_hz.value / 2.3e-2,
                                                            end_hz.error / 2.3e-2};

  const Spectrum lin_long = spectrum(ens.linear, "linear"), hz_long = spectrum(ens.hertz, "linear");
  const Spectrum lin_short = spectrum(ens.linear, "log"), hz_short = spectrum(ens.hertz, "log");
  for (const auto& [name, s] : {std::pair{"linear", &lin_long}, std::pair{"hertz", &hz_long}}) {
    const LineFit t = tail_fit(*s);
    o.values[std::string("tail_tau_fit_") + name] = {-1.0 / t.slope,
                                                     t.slope_error / (t.slope * t.slope)};
    o.values[std::string("tail_chi2_z_") + name] = {chi2_z(t.chi2, t.dof), 0};
    o.values[std::string("tail_fit_dof_") + name] = {double(t.dof), 0};
    const std::string file = name == std::string("linear") ? ens.linear : ens.hertz;
    const Series tau = read_dataset(file, "tail/tau_g");
    o.values[std::string("tau_g_ml_") + name] = {tau.value[0], tau.error[0]};
    const Series haz = read_dataset(file, "tail/tau_hazard");
    o.values[std::string("tau_g_hazard_") + name] = {haz.value[0], haz.error[0]};
  }
  int dof_long = 0, dof_short = 0;
  o.values["long_age_difference_z"] = difference_z(lin_long, hz_long, 1.0, 15.0, &dof_long);
  o.values["long_age_difference_bins"] = {double(dof_long), 0};
  o.values["short_age_difference_z"] = difference_z(lin_short, hz_short, 1e-3, 0.05, &dof_short);
  o.values["short_age_difference_bins"] = {double(dof_short), 0};

  std::ofstream(ctx.work_dir / "runs.txt")
      << "linear " << ens.linear << "\nhertz " << ens.hertz << "\n";
  std::ofstream(ctx.work_dir / "plateau.txt")
      << tc_lin << ' ' << tc_hz << ' ' << end_lin.value << ' ' << end_hz.value << '\n';
  o.notes.push_back("chi^2 tests use the jackknife errors of each bin and treat bins as "
                    "independent; z is the Wilson-Hilferty normal deviate of chi^2 (about N(0,1) "
                    "when the difference is noise).");
  return o;
}

} // namespace enduring::validation
