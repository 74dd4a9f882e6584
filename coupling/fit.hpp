// Calibration of the age-spectrum law from DEM run files (issue 5, `enduring fit RUN.h5 ...
// -o law.prm`; docs/theory.md "Calibration").
//
// Weighted least squares, weights 1/sigma^2 from the run files' standard errors:
//  1. rates, each directly against its measurement: the short-age breakage rates and the
//     stress lost through breaks per bin (rate-independent: binary collisions, Fig. 1), 1/c_s
//     from the long-age breakage rates of all runs (Eq. 23: 1/tau = gamma_dot_eq/c_s), and the
//     formation rate nu = nu_1 gamma_dot^beta across shear rates (log-linear);
//  2. the spectrum S_k of every run, by variable projection: the stress-loss rate of a short
//     bin is the measured loss through breaks plus a fitted unloading rate u_k >= 0 (contacts
//     unload before they break), the long bins lose stress at gamma_dot_eq/c_S (c_S fitted);
//     for given (u_k, c_S) the law's steady spectrum is linear in the per-bin stiffness scales
//     g_k and the onset stress, fitted by non-negative least squares (Lawson-Hanson) with
//     g_k >= 0 and a compressive onset; Levenberg-Marquardt over (ln u_k, ln 1/c_S) outside.
// Optionally (--oscillation) stage 2 also fits the storage moduli G' of oscillatory runs (the
// law's linear response about its steady state, linear in g_k): they fix g_k and u_k of bins in
// local equilibrium, which the steady spectrum measures only as g_k/u_k (docs/theory.md 10.6).
// The parameter covariance is the weighted-LS covariance of each stage (scaled by chi2/dof when
// that exceeds 1), with the uncertainty of stage 1 propagated into stage 2 by its Jacobian.
//
// Plain C++17 + Eigen + HDF5 (common/hdf5.hpp); no deal.II.
#pragma once

#include "common/age_partition.hpp"
#include "common/hdf5.hpp"
#include "coupling/law.hpp"

#include <Eigen/Dense>

#include <complex>
#include <initializer_list>
#include <limits>
#include <string>
#include <vector>

namespace enduring::law {

/// What one DEM run file provides for the calibration (one steady shear rate, flow frame).
/// Per-bin vectors have one entry per bin of the partition; errors are standard errors (NaN or
/// 0 where the run file has none: those points are not used).
struct CalibrationRun {
  static constexpr double nan = std::numeric_limits<double>::quiet_NaN();
  std::string source;             ///< file name (reports and errors)
  double shear_rate = 0.0;        ///< gamma_dot of the window
  AgePartition partition;         ///< /age_statistics/age_partition
  double tail_start = 2.0;        ///< where the run's long-age tail fit starts
  double volume = 1.0;            ///< box volume (summed over replicas): weights of the fabric mean
  double kt_ratio = nan;          ///< /constants@kt_ratio (NaN if absent)
  std::vector<double> n, n_error; ///< spectrum/n: contacts per volume
  std::vector<Mat3> S, S_error;   ///< spectrum/S (not symmetrized)
  std::vector<Mat3> S_dashpot, S_dashpot_error;       ///< spectrum/S_dashpot
  std::vector<double> hazard, hazard_error;           ///< spectrum/breakage_rate, 1/tau_g(a)
  std::vector<double> breaks, exposure;               ///< spectrum/breaks, spectrum/exposure
  std::vector<double> stress_rate, stress_rate_error; ///< spectrum/inverse_tau_S_pressure
  std::vector<Fabric> fabric;                         ///< spectrum/fabric2, fabric4 (flow frame)
  double formation = 0.0, formation_error = 0.0;      ///< contacts formed per volume per time
  double c_s_tail = nan, c_s_tail_lo = nan, c_s_tail_hi = nan; ///< tail/c_s (cross-check)
};

/// Reads a run file. Throws InputError with one line naming every missing dataset, or the
/// attribute and value that cannot be used (e.g. a window without shear).
CalibrationRun read_calibration_run(const std::string& path);

/// The transient datum that fixes the stiffness scales (docs/theory.md 10.6): a DEM run that
/// oscillates gamma_dot = A sin(2 pi t / T) from a sheared state (case 08), locked in over whole
/// cycles 1 ... C-1 of the replica-mean sigma_xz (background c0 + c1 t removed per cycle):
/// G' (in phase with the strain) and G'' (with the rate), their standard errors over cycles.
struct OscillationRun {
  std::string source;
  double period = 0.0, amplitude = 0.0; ///< T, A (the run's oscillate segment)
  /// The steady shear whose populations and rates the law's linear response is taken about
  /// (the pre-shear of case 08); set by `--oscillation-rate`, default the rate amplitude.
  double reference_rate = 0.0;
  double storage = 0.0, storage_error = 0.0, loss = 0.0, loss_error = 0.0;
  int cycles = 0; ///< cycles locked in
};

/// Reads an oscillation run file (/stress, /constants@schedule with one oscillate segment).
/// Throws InputError naming what is missing or what cannot be used. reference_rate <= 0: the
/// rate amplitude.
OscillationRun read_oscillation_run(const std::string& path, double reference_rate = 0.0);

/// The law's complex modulus G' + i G'' in sigma_xz for a small oscillatory simple shear of
/// period T superposed on its steady state at reference_rate (populations, rates and cohort
/// frames of that steady state; docs/theory.md 10.6). Exact for the law's continuous
/// equations without the tension clamp, to first order in the strain amplitude.
std::complex<double> complex_modulus(const Parameters& p, double reference_rate, double period);

/// A measured oscillation without noise: the law's complex modulus (the forward model).
OscillationRun forward_oscillation(const Parameters& p, double reference_rate, double period,
                                   double amplitude = 0.1);

/// Lock-in of a stress series over whole cycles (the same as validation case 08): per cycle
/// c = 1 ... cycles-1 of an oscillation gamma_dot = g0 sin(w (t - t0)), the least-squares fit
/// sigma_xz = c0 + c1 (t - t_mid) + a sin + b cos gives G' = -b/gamma_0, G'' = a/gamma_0
/// (gamma_0 = g0/w). Returns per cycle {G', G''}.
std::vector<std::pair<double, double>> lock_in_cycles(const std::vector<double>& time,
                                                      const std::vector<double>& sxz, double t0,
                                                      double period, double g0, int cycles);

/// A run file opened for reading; throws InputError (one clear line) when it is not an HDF5
/// file (`enduring fit` and coupling/perturbed.hpp read their run files through it).
h5::File open_run_file(const std::string& path);
/// Throws InputError naming every one of `datasets` (paths without the leading '/') and
/// /constants@schedule that the run file at path lacks, followed by `needs` in parentheses.
void require_run_data(const h5::File& file, const std::string& path,
                      std::initializer_list<const char*> datasets, const std::string& needs);

struct CalibrationOptions {
  static constexpr double nan = std::numeric_limits<double>::quiet_NaN();
  double long_age = nan; ///< first age of the long bins (Eq. 23); NaN: the runs' Tail start
  StiffnessModel stiffness = StiffnessModel::fabric;
  ObjectiveRate objective_rate = ObjectiveRate::jaumann;
  double tangential_ratio = nan; ///< fabric model k_t/k_n; NaN: the runs' kt_ratio, else 0
  double c_p = 0.0, c_f = 0.0;   ///< Eqs. 24-25: not measurable in steady shear, passed through
  /// How c_p, c_f were obtained (empty: passed through, not calibrated); `--perturbed` sets it
  /// to the perturbed-rest measurement's summary (coupling/perturbed.hpp).
  std::string c_p_source;
  double shear_rate_min = 1e-6;
  double confidence = 0.95; ///< of the reported intervals (normal quantile)
  double noise_limit = 0.3; ///< relative data error above which a bin is noise-limited
  /// Short-age stress-loss rates: false, the measured 1/tau_S (stress leaving through breaks);
  /// true, 1/tau_S = 1/tau_g (Eq. 13's single relaxation time per age).
  bool stress_rate_from_population = false;
  /// Short-age rates (population and stress loss through breaks) linear in the shear rate,
  /// r0 + r1 gamma_dot_eq, fitted per bin across the runs (docs/theory.md 10.1); false, or one
  /// shear rate: rate-independent (the weighted mean over the runs).
  bool short_rate_slopes = true;
  /// With slopes: negative slopes act only up to the fastest calibrated rate (law.prm `Slope
  /// limit rate`); false, linear beyond it too (clamped at 0).
  bool slope_limit_at_fastest = false;
  /// Stiffness scales that depend on the shear rate (docs/theory.md 3.3b): g_k at the slowest
  /// and at the fastest run, linear in ln gamma_dot_eq between them, constant outside; false
  /// (the default: on the quick tier it deepens the flow curve's dip and the Couette cell loses
  /// ellipticity), or one shear rate: one g_k per bin.
  bool rate_dependent_stiffness = false;
  /// Strain-age stiffness (docs/theory.md 3.3c): 0 (the default), the stiffness maps are per age
  /// bin; > 0, per stiffness-age bin at this reference rate gamma_r (law.prm Stiffness strain
  /// rate); < 0, at the geometric mean of the runs' gamma_dot_eq. Not with
  /// rate_dependent_stiffness.
  double stiffness_strain_rate = 0.0;
  /// Unloading per unit strain (docs/theory.md 3.3d): the short bins' fitted unloading slopes
  /// u1_k (per age bin, in gamma_dot_eq) are replaced by unloading rates per unit strain U_j of
  /// the short stiffness bins, U_j >= 0 (law.prm Unloading per strain; the long stiffness bins
  /// share the last short bin's); a cohort in stiffness bin j loses stress at U_j gamma_dot_eq.
  /// Needs stiffness_strain_rate != 0. false (the default): the slopes u1_k.
  bool strain_unloading = false;
  /// Run-to-run scatter (docs/theory.md 10.9): a relative error common to all of one run's
  /// spectrum (its level: the packing differs between runs, which the run's own jackknife
  /// cannot see). < 0: estimated from runs at equal shear rates (replicate_scatter; 0 without
  /// replicates); 0: none (the default: one replicate pair, as on the quick tier, is one degree
  /// of freedom, and the levels it frees wreck the fit there); > 0: this value.
  double run_scatter = 0.0;
  /// Short-age stress-loss rate = the rate above + a fitted unloading rate u_k >= 0 (false:
  /// u_k = 0, the closure before the unloading rates).
  bool fit_unloading = true;
  /// Long bins lose stress at gamma_dot_eq/c_S with c_S fitted (false: c_S = c_s).
  bool fit_stress_weissenberg = true;
  /// Collisional pressure rates q_k >= 0 fitted with the stiffness scales (false: none).
  bool fit_pressure = true;
  /// Oscillatory moduli fitted with the spectrum in stage 2 (they fix the stiffness scales and
  /// unloading rates that the steady spectrum only measures as ratios; docs/theory.md 10.6).
  std::vector<OscillationRun> oscillations;
  /// Fit G'' of the oscillations too (false: G' only, G'' is reported as a check).
  bool fit_loss_modulus = false;
  /// Fit the contact viscosity eta (Kelvin-Voigt dashpots, docs/theory.md 3.3a) with the
  /// stiffness scales: one more NNLS column (the steady viscous stress of every bin, and i w
  /// eta_eff in G'' when G'' is fitted). false: eta = 0.
  bool fit_viscosity = false;
  /// Formation in the quasi-static limit below the slowest calibrated rate (law.prm
  /// `Formation/Quasi-static rate` = that rate, docs/theory.md 3.4): nu per unit strain constant
  /// there instead of the fitted power law, whose beta < 1 makes the long-age population
  /// nu c_s / gamma_dot_eq and the steady stress grow without bound as gamma_dot -> 0 (10.7).
  bool quasistatic_formation = true;
  /// The rates of the fitted law's steady flow curve in the report (docs/theory.md 10.7):
  /// [max(flow_curve_from, gamma_dot_min), flow_curve_factor x the largest calibrated rate],
  /// flow_curve_per_decade log-spaced rates.
  double flow_curve_from = 1e-4, flow_curve_factor = 2.0;
  int flow_curve_per_decade = 8;
  /// The steady flow curve held non-decreasing at those rates (docs/theory.md 10.7): stage 2
  /// solves its linear parameters under sigma_xz(r_{i+1}) >= (r_{i+1}/r_i)^s sigma_xz(r_i),
  /// s = flow_curve_min_slope (a floor on d ln sigma_xz / d ln gamma_dot), with
  /// nnls_constrained. A falling flow curve makes a Couette cell ill-posed: its shear band
  /// localizes to the mesh. false: unconstrained (the curve is only reported).
  bool monotone_flow_curve = false;
  double flow_curve_min_slope = 0.0;
};

/// The steady flow curve of a law at a set of rates: sigma_xz and pressure (closed form).
struct FlowCurve {
  std::vector<double> rate, shear, pressure;
  /// min over consecutive rates of the slopes d sigma_xz / d gamma_dot, dp / d gamma_dot
  /// (finite differences) and where they occur.
  double min_shear_slope = 0.0, min_pressure_slope = 0.0;
  double min_shear_slope_rate = 0.0, min_pressure_slope_rate = 0.0;
  /// The largest fall as the rate rises: max over rates i < j of (s_i - s_j) / |s_i| (0 for a
  /// curve that never falls), and the rates i, j where it occurs.
  double shear_drop = 0.0, pressure_drop = 0.0;
  double shear_drop_from = 0.0, shear_drop_to = 0.0, pressure_drop_from = 0.0,
         pressure_drop_to = 0.0;
};
FlowCurve flow_curve(const Parameters& p, const std::vector<double>& rates);
/// log-spaced rates from lo to hi, per_decade per decade, both ends included.
std::vector<double> log_rates(double lo, double hi, int per_decade);

/// Goodness of fit of one measured quantity.
struct Residual {
  std::string quantity;
  std::size_t points = 0, parameters = 0;
  double chi2 = 0.0;  ///< sum of squared normalized residuals
  bool fitted = true; ///< false: a check the fit did not use
  double per_dof() const;
};

/// The run-to-run scatter of steady runs at equal shear rates (docs/theory.md 10.9): per
/// quantity (total sigma_xz and pressure of the spectrum), the pooled variance of the runs'
/// relative deviations from their group's mean, less the mean relative jackknife variance,
/// s^2 = sum (x_i - mean)^2/mean^2 / sum (n_g - 1) - mean(sigma_i^2/mean^2) (clamped at 0);
/// value = sqrt of the two variances' mean. groups: rates with two or more runs.
struct RunScatter {
  double value = 0.0, shear = 0.0, pressure = 0.0;
  double jackknife = 0.0; ///< the runs' mean relative jackknife error of sigma_xz
  std::size_t groups = 0, runs = 0;
};

struct Calibration {
  Parameters parameters; ///< the calibrated law (validated)
  /// The fitted parameter vector: short population rates, short stress-loss rates through
  /// breaks b_k (both at rest), 1/c_s, ln nu_1, beta, the slopes of the two short rates in
  /// gamma_dot_eq (0 when not fitted) (stage 1: stage1_size entries); short unloading rates u_k,
  /// 1/c_S, their slopes u1_k (with strain_unloading: the unloading per strain U_j of the short
  /// stiffness bins), stiffness scales g_k, collisional pressure rates q_k, onset ray
  /// weights t_r (onset = -sum t_r E_r) (stage 2). The law's short stress rates are b_k + u_k.
  std::vector<std::string> names;
  Eigen::VectorXd theta;
  Eigen::MatrixXd covariance; ///< of theta (0 rows/columns: fixed, or at a bound)
  std::vector<bool> at_bound; ///< per theta entry: held at 0 by the non-negativity
  std::size_t short_bins = 0;
  static std::size_t stage1_size(std::size_t short_bins) { return 4 * short_bins + 3; }
  /// The stage-2 rates: u_k, 1/c_S, the slopes u1_k of u_k in gamma_dot_eq (or U_j).
  static std::size_t stage2_rates_size(std::size_t short_bins) { return 2 * short_bins + 1; }
  bool short_rate_slopes = false; ///< the short rates have fitted slopes in gamma_dot_eq
  /// theta's slots of u1_k hold U_j (CalibrationOptions::strain_unloading; docs/theory.md 3.3d)
  bool strain_unloading = false;
  /// The stiffness scales have a fast node (theta's last K entries; law.prm Stiffness scales
  /// fast) at stiffness_rate_fast, the slow one at stiffness_rate_slow (gamma_dot_eq).
  bool rate_dependent_stiffness = false;
  double stiffness_rate_slow = 0.0, stiffness_rate_fast = 0.0;
  double run_scatter = 0.0; ///< the common relative error of each run's spectrum (10.9)
  RunScatter replicates;    ///< what the replicates measured (groups = 0: none)
  bool fit_unloading = true, fit_stress_weissenberg = true, fit_pressure = true; ///< options
  std::string c_p_source;                ///< CalibrationOptions::c_p_source
  std::size_t iterations = 0;            ///< Levenberg-Marquardt iterations of stage 2
  std::size_t unresolved_directions = 0; ///< stage-2 directions the data do not constrain
  std::vector<Mat3> onset_rays;          ///< E_r (positive semidefinite, flow frame)

  // Standard errors in the units of law.prm.
  /// stress_rate_error: of the law's total short stress rates b_k + u_k.
  std::vector<double> population_rate_error, stress_rate_error, stiffness_scale_error;
  std::vector<double> pressure_rate_error;        ///< q_k
  double viscosity_error = 0.0;                   ///< eta
  std::vector<double> stiffness_scale_fast_error; ///< empty without a rate-dependent stiffness
  std::vector<double> break_stress_rate, break_stress_rate_error; ///< b_k (measured)
  std::vector<double> unloading_rate, unloading_rate_error;       ///< u_k (fitted)
  /// Of the short rates' slopes r1 (empty when short_rate_slopes is false); the stress rate's
  /// slope is the sum of the measured breaks' b1_k and the fitted unloading's u1_k >= 0.
  std::vector<double> population_rate_slope_error, stress_rate_slope_error;
  std::vector<double> break_stress_rate_slope, break_stress_rate_slope_error;
  std::vector<double> unloading_rate_slope, unloading_rate_slope_error;
  /// With strain_unloading: U_j of the short stiffness bins and their standard errors (the law's
  /// Unloading per strain repeats the last one for the long bins); the slopes u1_k are then 0.
  std::vector<double> unloading_per_strain, unloading_per_strain_error;
  double c_s_error = 0.0, c_s_lo = 0.0, c_s_hi = 0.0; ///< interval from the one of 1/c_s
  double c_S_error = 0.0, c_S_lo = 0.0, c_S_hi = 0.0; ///< the same for c_S (0: not fitted)
  double formation_coefficient_error = 0.0, formation_exponent_error = 0.0;
  Mat3 onset_error = Mat3::Zero();

  std::vector<Residual> residuals;
  std::vector<bool> noise_limited; ///< per bin
  std::vector<std::string> notes;  ///< what the report should say (fallbacks, warnings)
  std::vector<double> shear_rates; ///< of the runs, in order
  std::vector<std::string> sources;
  double confidence = 0.95;

  std::vector<Mat6> unit_stiffness;                ///< per bin, the law's stiffness at scale 1
  std::vector<OscillationRun> oscillations;        ///< the oscillation data fitted (if any)
  std::vector<std::complex<double>> modulus;       ///< the law's G' + i G'' at their periods
  std::vector<std::complex<double>> modulus_error; ///< standard errors (real, imaginary)

  /// The fitted law's steady flow curve on CalibrationOptions' flow-curve rates (a check: it
  /// falls with the rate somewhere when min_shear_slope < 0, docs/theory.md 10.7).
  FlowCurve flow;
  /// CalibrationOptions::monotone_flow_curve and flow_curve_min_slope, and the rates r_{i+1}
  /// whose constraint binds.
  bool monotone_flow_curve = false;
  double flow_curve_min_slope = 0.0;
  std::vector<double> flow_binding;

  /// The law's parameters for a parameter vector (the structure of this calibration; not
  /// validated, so that finite-difference neighbours of theta can be evaluated).
  Parameters parameters_of(const Eigen::VectorXd& theta) const;
  /// The human-readable fit report (residual per quantity, per-bin table, noise-limited bins).
  std::string report;
};

RunScatter replicate_scatter(const std::vector<CalibrationRun>& runs);

/// Fits the law to one or several runs (different shear rates). Throws InputError if the runs
/// cannot be combined (different partitions) or lack what a parameter needs (no long-age
/// breaks for c_s, no spectrum).
Calibration calibrate(const std::vector<CalibrationRun>& runs,
                      const CalibrationOptions& options = {});

/// law.prm of the calibration (coupling/law_prm.hpp to_prm) with the uncertainties as comments.
std::string calibrated_prm(const Calibration& c);

/// The law's steady state in simple shear v_x = gamma_dot z after a large strain: per bin the
/// contacts per volume, their mean age and the stress carried. Exact for the law's continuous
/// equations (piecewise-constant rates, Jaumann cohort rotation exp(W a); Green-Naghdi: no
/// rotation, its spin vanishing at large strain), tension clamp off. Needs the long-age rate
/// gamma_dot_eq/c_s > 0.
struct SteadySpectrum {
  std::vector<double> n, mean_age;
  std::vector<Mat3> S;
  Mat3 total() const;
};
SteadySpectrum steady_spectrum(const Parameters& p, double shear_rate);

/// The calibrated law at another shear rate with standard errors propagated from the
/// calibration's covariance (finite-difference Jacobian).
struct Prediction {
  SteadySpectrum value;
  std::vector<Mat3> S_error;
  Mat3 total = Mat3::Zero(), total_error = Mat3::Zero(); ///< sum of S, symmetric part
  double pressure = 0.0, pressure_error = 0.0;           ///< -tr(total)/3
  double formation = 0.0, formation_error = 0.0;
};
Prediction predict(const Calibration& c, double shear_rate);

/// min ||A x - b|| subject to x >= 0 (Lawson & Hanson's active-set method, docs/theory.md).
Eigen::VectorXd nnls(const Eigen::MatrixXd& A, const Eigen::VectorXd& b);

/// min ||A x - b|| subject to x >= 0 and G x >= 0: nnls's solution when it satisfies G x >= 0,
/// else a primal active-set method from x = 0 (which must be feasible, as it is for these
/// homogeneous constraints). active: the rows of G in the final working set (empty when nnls's
/// solution is returned unchanged).
struct ConstrainedSolution {
  Eigen::VectorXd x;
  std::vector<int> active;
};
ConstrainedSolution nnls_constrained(const Eigen::MatrixXd& A, const Eigen::VectorXd& b,
                                     const Eigen::MatrixXd& G);

/// A measured run without noise: what a DEM run at this shear rate would give if the law were
/// exact (the forward model of the calibration; tests and the report use it). unloading: the
/// part u_k of each short stress rate that is not lost through breaks (empty: none), so the
/// measured stress-loss rate through breaks is stress_rate_k - u_k; the long bins report their
/// population rate as the loss through breaks.
CalibrationRun forward_run(const Parameters& p, double shear_rate,
                           const std::vector<double>& unloading = {});

/// A run the calibration did not use, against the calibration's prediction at its shear rate:
/// total sigma_xz, pressure and formation rate (difference over the combined standard error)
/// and the spectrum's chi2 per point with the data and prediction errors combined.
struct HeldOutCheck {
  double shear_rate = 0.0;
  double xz = 0.0, xz_data = 0.0, xz_sigma = 0.0; ///< prediction, data, combined error
  double pressure = 0.0, pressure_data = 0.0, pressure_sigma = 0.0;
  double formation = 0.0, formation_data = 0.0, formation_sigma = 0.0;
  double spectrum_chi2 = 0.0;
  std::size_t spectrum_points = 0;
  std::string report;
};
HeldOutCheck check_held_out(const Calibration& c, const CalibrationRun& run);

/// `enduring fit RUN.h5 [RUN.h5 ...] -o LAW.prm [options]`. Returns the exit code.
int fit_main(const std::vector<std::string>& args);

} // namespace enduring::law
