// Helpers shared by the case drivers: running `enduring` itself (under MPI for ensembles),
// DEM runs shared by several cases (cached by their inputs, tier and code), replica and block
// statistics.
#pragma once

#include "validation/case.hpp"

#include <filesystem>
#include <functional>
#include <string>
#include <vector>

namespace enduring::validation {

/// Runs this program with args (as a subprocess; under mpiexec with `ranks` ranks if > 1).
/// Throws std::runtime_error with the log file's name if it fails.
void run_enduring(const std::vector<std::string>& args, int ranks, const std::string& log);

/// Mean and standard error (sample standard deviation / sqrt(n)) of replica values.
Measurement replica_mean(const std::vector<double>& values);

/// The program run_enduring starts; empty (the default): this executable (/proc/self/exe).
/// Tests that are not `enduring` themselves set it to the built `enduring`.
void set_enduring_program(const std::string& path);

/// A steady-shear DEM run shared by several cases (cases 02-05 and 12 use one ensemble per
/// contact model). It lives in WORK/../shared/NAME/run.h5 and is reused when its key matches:
/// the parameter file's text, the tier, the ranks, the git SHA and a hash of the program
/// itself (so a rebuilt program in a dirty tree never reuses a stale run). Concurrent callers
/// (validate --jobs N) wait on a lock file instead of running it twice.
struct SharedRun {
  std::string file;     ///< the merged run file
  bool reused = false;  ///< found in the cache
  double seconds = 0.0; ///< wall time of the run (0 when reused)
};
SharedRun shared_dem_run(const CaseContext& ctx, const std::string& name,
                         const std::filesystem::path& prm, int ranks);

/// Delete-one-block jackknife of a scalar function of summed block sums (dem/stats/jackknife).
Measurement jackknife(const std::vector<std::vector<double>>& blocks,
                      const std::function<double(const std::vector<double>&)>& f);

/// The raw block sums of some fields of a run file's /age_statistics/raw (one vector per time
/// block, fields concatenated in the order asked); offsets[i] is where field i starts.
struct RawBlocks {
  std::vector<std::vector<double>> blocks;
  std::vector<std::size_t> offsets, sizes;
};
RawBlocks read_raw_blocks(const std::string& file, const std::vector<std::string>& fields);

/// A derived /age_statistics dataset with its jackknife error (zeros if it has none).
struct Series {
  std::vector<double> value, error;
};
Series read_dataset(const std::string& file, const std::string& name);

/// Wilson-Hilferty normal deviate of a chi-square value with dof degrees of freedom: about
/// N(0, 1) when the data agree with the model within their errors (0 for dof = 0).
double chi2_z(double chi2, int dof);

/// Weighted least-squares straight line y = a + b x (weights 1/err^2): slope b with its
/// standard error from the errors of y, and chi^2 of the fit.
struct LineFit {
  double intercept = 0.0, slope = 0.0, slope_error = 0.0, intercept_error = 0.0, chi2 = 0.0;
  int dof = 0;
};
LineFit fit_line(const std::vector<double>& x, const std::vector<double>& y,
                 const std::vector<double>& err);

/// The normal dashpots' share of the steady shear stress, sigma^d_xz (symmetric part, all ages:
/// /age_statistics/raw/S_dashpot over the sampled volume-time), with its block jackknife error.
/// In steady shear a contact approaches while it lies in the compressive quadrant and separates
/// in the extensional one, so its dashpot adds a small positive shear stress; a dashpot that
/// misses the streaming part of the relative velocity opposes the streaming motion instead,
/// sigma^d_xz ~ -eta gamma_dot (the smoke suite's negative control).
Measurement dashpot_shear_stress(const std::string& file);

/// Whether m meets c (the runner's rule, validation/cli/validate.cpp, for tests).
bool meets(const Criterion& c, const Measurement& m);

/// A simple CSV writer for the figures: a header line and rows.
void write_csv(const std::filesystem::path& file, const std::string& header,
               const std::vector<std::vector<double>>& rows);

} // namespace enduring::validation

namespace enduring::validation {

/// The steady-shear ensembles of cases 02-05 and 12 (gamma_dot = 0.1, theta_p = 0.6), one per
/// contact model; their inputs are 02_age_spectra/TIER.prm (linear) and TIER_hertz.prm
/// (Hertz). The quick tier runs each as one process (both at once when both are asked for);
/// the paper tier runs each as two replicas over two MPI ranks, one after the other.
struct SteadyEnsemble {
  std::string linear, hertz; ///< merged run files ("" if not asked for)
  std::vector<std::string> notes;
};
SteadyEnsemble steady_ensemble(const CaseContext& ctx, bool linear, bool hertz);

/// Binary collision times at the paper's constants (K_n = 2e5, R_e = 20.04, m = R = 1): the
/// linear pi/omega_d, and Hertz at the relative velocity v by a converged Runge-Kutta solution
/// of m_eff x'' = -K_n x^1.5 - R_e x' (case 01 checks both against the engine).
double linear_collision_time();
double hertz_collision_time(double v);

} // namespace enduring::validation
