// DEM runs and analyses shared between cases: case 06's runs at several shear rates (case 09
// calibrates the law on them), case 07's stop branch and case 08's oscillation branches (case 09
// predicts them with the law), case 10's kicked and unkicked stops (case 11 takes c_l from
// them). Each is a shared run of support.hpp (cached by its input text, the program, the tier and
// the ranks; locked), so whichever case asks first runs it and the others reuse it.
#pragma once

#include "common/stress.hpp"
#include "validation/cases/preshear.hpp"
#include "validation/cases/support.hpp"

#include <string>
#include <vector>

namespace enduring::validation {

// ---- case 06 -------------------------------------------------------------------------------
/// The shear rates of case 06 in a tier.
std::vector<double> relaxation_rates(Tier tier);
/// The seeds of case 06's runs in a tier: one run per rate and seed. The quick tier has one
/// seed (the TIER.prm's); the paper tier two, because one run's stress level scatters 3-4 times
/// more than its time-block errors say (docs/validation.md, "A second seed").
std::vector<int> relaxation_seeds(Tier tier);
/// Case 06's steady run at `rate` and `seed` (input: validation/cases/06_relaxation_time/TIER.prm
/// plus the seed, schedule and statistics window the rate needs). `window_start` and
/// `window_end` receive the statistics window (time).
SharedRun relaxation_rate_run(const CaseContext& ctx, double rate, int seed,
                              double* window_start = nullptr, double* window_end = nullptr);

// Every branched run below has one MPI rank per branch of the pre-shear (pre.size(): every
// replica at every state time, preshear.hpp); replica file b of the run is branch b. Callers
// that loop over the first pre.replicas branches get each replica's end state, as before the
// pre-shear had several states.

// ---- case 07 -------------------------------------------------------------------------------
/// How long case 07's branch stays stopped in a tier.
double stop_duration(Tier tier);
/// Case 07's branches: every pre-shear state stopped for stop_duration(tier).
SharedRun shear_stop_run(const CaseContext& ctx, const Preshear& pre);

/// Case 07's measures of one stopped history (README.md of case 07): the drops of sigma_xz and
/// of the normal stresses from just before the stop (the last 0.1 time units) to the plateau
/// (from 0.5 after the stop), also against the whole last fifth of the pre-shear (*_window);
/// when sigma_xz comes within 10% of the drop; and the plateau's change over the steady-state
/// fluctuation (infinite for a history without fluctuations). The steady window is the last
/// `window` time units before the stop (0: the last fifth of [0, t_stop]).
struct StopMetrics {
  double shear_drop, normal_drop, drop_time, plateau_change, shear_drop_window, normal_drop_window;
};
StopMetrics stop_metrics(const std::vector<StressSample>& samples, double t_stop, double t_end,
                         double window = 0.0);
/// The steady window before the stop that case 07 uses in a tier (shorter than the spacing of
/// the pre-shear's states, so one replica's windows do not overlap).
double stop_window(Tier tier);

// ---- case 08 -------------------------------------------------------------------------------
/// The rate amplitude of case 08 (the paper's 0.1).
constexpr double oscillation_amplitude = 0.1;
struct OscillationPlan {
  double period;
  int cycles;
};
/// The periods of case 08 (1e-4 ... 1e-1) and their cycle counts.
std::vector<OscillationPlan> oscillation_plans();
/// Case 08's branches at one period: gamma_dot = 0.1 sin(2 pi t / T) from every pre-shear state.
SharedRun oscillation_run(const CaseContext& ctx, const Preshear& pre, const OscillationPlan& p);
/// "0.001" for 1e-3: the period's tag in file and value names.
std::string period_tag(double period);

/// Per-cycle lock-in of sigma_xz against the strain: over one whole cycle fit
/// sigma = c0 + c1 (t - t_mid) + a sin(w t) + b cos(w t). With gamma_dot = g0 sin(w t) the
/// oscillating strain is -gamma_0 cos(w t), gamma_0 = g0 / w: G' gamma_0 = -b (in phase with
/// the strain), G'' gamma_0 = a (in phase with the rate), delta = atan2(a, -b), and the energy
/// dissipated per unit volume and cycle is pi gamma_0 a (the area of the loop).
struct Cycle {
  double g_storage, g_loss, lag, dissipated, background, slope, peak;
};
/// Cycles 1 ... cycles-1 (the first is the switch from steady shear) of a stress series whose
/// oscillation starts at time t0.
std::vector<Cycle> lock_in(const std::vector<StressSample>& samples, double t0, double period,
                           double g0, int cycles);
/// The lag of the stress net of a viscous part eta gamma_dot (the normal dashpots' stress, in
/// phase with the strain rate): atan2(G'' - eta omega, G') at angular frequency omega (case 08).
double lag_net_of_viscous(double g_storage, double g_loss, double eta, double omega);
/// Mean and standard error of one field over cycles.
Measurement mean_of(const std::vector<Cycle>& cs, double Cycle::*field);

// ---- case 10 -------------------------------------------------------------------------------
/// Case 10's perturbation: kick amplitude, kick rate, the time after the stop when the kicks
/// start (t_b) and the stopped duration.
struct KickPlan {
  double amplitude, kick_rate, t_b, duration;
};
KickPlan kick_plan(Tier tier);
/// Case 10's runs: every pre-shear state kicked (own kicks per rank) and unkicked (the control),
/// so that kicked and still branch b start from the same state.
struct SlowRuns {
  SharedRun kicked, still;
};
SlowRuns slow_relaxation_runs(const CaseContext& ctx, const Preshear& pre);
/// Fits of a relaxing quantity s(t) sampled at times t >= t_b after a stop (t_s = 0), with
/// x = ln(t / t_b): the power law of Eq. 28, ln s = A - c_l x; the logarithmic law of Eq. 30,
/// s = s_b (1 - c x); and the curvature C of ln s = A + B x + C x^2, which is 0 for the power
/// law and -c^2/2 for the logarithmic law (ln(1 - c x) = -c x - c^2 x^2 / 2 - ...). rms_power
/// is the rms residual of ln s, rms_log that of s relative to s_b; decay is the relative decay
/// of the fitted logarithmic line over the samples; x_max the last x.
struct RelaxationFits {
  double c_l = 0, c_log = 0, curvature = 0, curvature_error = 0, decay = 0, rms_power = 0,
         rms_log = 0, x_max = 0;
};
RelaxationFits relaxation_fits(const std::vector<double>& t, const std::vector<double>& s,
                               double t_b);

} // namespace enduring::validation
