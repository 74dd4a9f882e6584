// Contact-age statistics (issue 4): the observer layer that turns the engine's contact events and
// contact samples into the seed paper's distributions (Figs. 1-7), with standard errors.
//
// Layer (STYLE.md item 6): AgeStatistics is a dem::ContactObserver outside the force loop, used
// as initialise / evaluate / finish around the time loop. It is fed by
//   formed / broken (or broken_with_state)   events, delivered by the engine after each step;
//   begin_sample + sample(ContactSample)...  a sample of all current contacts every interval.
// The window opens at the first sample (at or after Window start) and closes at the last sample
// (at or after Window end); events count if they happen inside (t0, t1].
//
// Exact exposure. A contact born at b and alive in the window during [s, e] (s = max(t0, b),
// e = min(t1, death)) spends in age bin [a_k, a_{k+1}) the time
//   |[b + a_k, b + a_{k+1}) intersected with [s, e]|.
// It is added when the contact breaks (the break event carries b) or, for the survivors, at
// finish() from the last sample. So the breakage rate 1/tau_g(a_k) = breaks in bin / exposure
// in bin (Eqs. 6-7, directly) has no sampling error in its denominator.
//
// Why breaks sample P_L without bias. In a steady window, breakage events form a stationary
// process; the life span of the contact breaking at time t is distributed as P_L whatever t is.
// Every break in the window is counted with its true life span (birth times are known, also for
// contacts born before t0), so breaks-in-window sample P_L exactly. (Counting only contacts
// born *and* broken in the window would under-represent long lives; sampling the ages of
// existing contacts gives P_g, the length-biased distribution instead.)
//
// Errors. All raw sums are kept per time block (Blocks equal blocks of the nominal window);
// merging replicas adds block by block, so merge(A, B) equals accumulating both streams in one
// accumulator with the summed volume and particle number. Every derived quantity is a function
// of the summed raw sums and gets the delete-one-block jackknife error (jackknife.hpp); blocks
// must be long against the long-age relaxation time tau_g for the errors to hold.
#pragma once

#include "common/age_partition.hpp"
#include "common/hdf5.hpp"
#include "common/histogram.hpp"
#include "common/tensor.hpp"
#include "dem/observers.hpp"

#include <cstddef>
#include <limits>
#include <string>
#include <vector>

namespace enduring::dem {
class Simulation;
}

namespace enduring::dem::stats {

/// An age interval [lo, hi) (hi may be infinite).
struct AgeGroup {
  double lo = 0.0, hi = std::numeric_limits<double>::infinity();
};

struct AgeStatisticsSettings {
  double window_start = 0.0; ///< first sample at or after this time
  double window_end = 1.0;   ///< last sample at or after this time
  double interval = 0.01;    ///< sampling interval of the contact samples
  int blocks = 10;           ///< time blocks for the jackknife errors (>= 2 for errors)
  AgePartition partition = AgePartition::standard();
  /// Presentation binnings of P_g and P_L: logarithmic for short ages (Fig. 1), linear for long
  /// ages (Fig. 2).
  double log_lo = 1e-4, log_hi = 1.0;
  int log_bins = 40;
  double linear_hi = 25.0;
  int linear_bins = 50;
  /// Age groups of the direction maps [P_d], Eq. 9 (Figs. 3-6).
  std::vector<AgeGroup> direction_groups = {{0.0, std::numeric_limits<double>::infinity()},
                                            {0.0, 0.01},
                                            {2.0, 3.0},
                                            {4.0, std::numeric_limits<double>::infinity()}};
  /// Where the exponential long-age tail of P_g starts (the fit of Eq. 6 with constant tau_g).
  double tail_start = 2.0;
  /// Ages a for the stress carried by contacts older than a; 1/gamma_dot is added when the
  /// shear rate is positive.
  std::vector<double> stress_ages = {1.0};
  double confidence = 0.95; ///< of the intervals (Student t, blocks - 1 degrees of freedom)
  /// The time step of the run (0: ages are exact, as in synthetic streams). The engine sees a
  /// contact first at the end of the step in which it formed and last at the end of the step
  /// before it broke, so a sampled age a stands for true ages spread uniformly over [a, a + dt)
  /// and a recorded life span L for true ones spread triangularly over (L - dt, L + dt). The
  /// P_g and P_L histograms and P_g(0) spread each count accordingly; without it, bins narrower
  /// than dt alias (a bin holds one multiple of dt or none) and P_g(0), estimated below the
  /// first log edge, depends on how t - birth rounds.
  double age_resolution = 0.0;

  /// Throws InputError naming the first bad entry (keys "Age statistics/...").
  void validate() const;
};

/// A derived dataset: values, their standard errors (empty if none) and its documentation.
struct Dataset {
  std::string name; ///< path below the accumulator's group, e.g. "spectrum/S"
  h5::Shape shape;
  std::vector<double> value, error;
  std::string meaning;
};

/// The exponential fit of the long-age tail (Eq. 6 with constant tau_g) and Eq. 23.
struct TailFit {
  double tau = 0.0, error = 0.0;                ///< tau_g and its standard error
  double lo = 0.0, hi = 0.0;                    ///< confidence interval of tau_g
  double c_s = 0.0, c_s_lo = 0.0, c_s_hi = 0.0; ///< c_s = tau_g gamma_dot (Eq. 23)
  double samples = 0.0;                         ///< sampled contacts (or breaks) in the tail
};

/// A presentation binning as the per-contact and per-break paths use it: Histogram's edges
/// and the log scale's ln(hi / lo), computed once (Histogram::edge calls std::pow), the same
/// values.
struct Binning {
  bool log = false;
  double lo = 0.0, hi = 1.0, span = 1.0; ///< span: hi - lo, or ln(hi / lo)
  std::vector<double> edge;              ///< Histogram::edge(0 .. bins)
  Binning() = default;
  explicit Binning(const Histogram& h);
  std::size_t bins() const { return edge.size() - 1; }
  /// The bin of x, or bins() if outside [lo, hi).
  std::size_t bin(double x) const;
};

class AgeStatistics : public ContactObserver {
public:
  explicit AgeStatistics(AgeStatisticsSettings settings);

  // ---- around the time loop of a Simulation
  /// Registers as the simulation's observer and takes volume, particles and the current shear
  /// rate (call it when the steady shear of the window is already applied).
  void initialise(Simulation& sim);
  /// Takes a sample of all contacts if one is due (call after each step).
  void evaluate(const Simulation& sim);
  /// Takes the closing sample if it was not taken yet (only once sim.time() >= Window end),
  /// then finish().
  void finish(const Simulation& sim);

  // ---- the same for any contact stream (synthetic streams in tests)
  /// volume and particles of the box; shear_rate for Eq. 23 and the 1/gamma_dot stress age.
  void initialise(double volume, std::size_t particles, double shear_rate);
  /// Whether a sample is due at this time (the window is open or may open).
  bool due(double time) const;
  /// Starts a sample at this time; sample() calls for every current contact follow.
  void begin_sample(double time);
  void sample(const ContactSample& c) override;
  /// Closes the window at the last sample; the contacts of that sample are the survivors.
  /// Throws std::logic_error if the last sample was before Window end.
  void finish();
  bool finished() const { return finished_; }

  // ---- events (delivered in time order; events outside (t0, t1] are ignored)
  void formed(std::size_t i, std::size_t j, double birth_time, double time) override;
  void broken(std::size_t i, std::size_t j, double birth_time, double time) override;
  /// A break with the contact's last state in contact (force and branch of its last evaluation
  /// with overlap): also feeds the stress-weighted breakage rate 1/tau_S(a). Breaks reported
  /// through broken() alone leave 1/tau_S(a) NaN (counts/breaks_with_state < counts/breaks).
  void broken_with_state(const ContactSample& last, double time) override;

  // ---- results
  /// Adds a replica (same settings and sample times): raw sums add block by block.
  void merge(const AgeStatistics& other);
  /// All derived datasets with jackknife errors (docs/hdf5.md).
  std::vector<Dataset> results() const;
  /// tau_g from the mean excess age of sampled contacts older than Tail start (the maximum
  /// likelihood fit of P_g ~ exp(-a/tau_g)), with c_s (Eq. 23).
  TailFit tail_fit() const;
  /// The same from the tail hazard: exposure / breaks beyond Tail start.
  TailFit tail_fit_hazard() const;

  /// Writes /<group> (settings as attributes, raw block sums under raw/, derived datasets with
  /// their _error siblings, the age partition and AgeTotals-compatible spectrum/n, spectrum/S).
  void write(const h5::Location& where, const std::string& group = "age_statistics") const;
  static AgeStatistics read(const h5::Location& where, const std::string& group = "age_statistics");

  const AgeStatisticsSettings& settings() const { return settings_; }
  /// The raw sums, one vector per time block, laid out as raw_fields() in order.
  const std::vector<std::vector<double>>& raw_blocks() const { return blocks_; }
  std::vector<std::string> raw_fields() const;
  double volume() const { return volume_; }
  std::size_t particles() const { return particles_; }
  int replicas() const { return replicas_; }
  double shear_rate() const { return shear_rate_; }
  double window_begin() const { return t0_; }
  double window_end() const { return t1_; }
  std::size_t sample_instants() const { return instants_; }

private:
  /// Offsets of the raw fields in one block's sums.
  struct Layout {
    struct Field {
      std::string name;
      h5::Shape shape;
      std::size_t offset, size;
    };
    std::vector<Field> fields;
    std::size_t size = 0;
    std::size_t add(const std::string& name, h5::Shape shape);
  };
  struct Offsets {
    std::size_t sample_volume, volume_time, particle_time, sampled, pg_log, pg_lin, pg_young, n, S,
        S_dashpot, fn, nn, nnnn, S_older, dir, dir_n, tail_n, tail_excess, formed, broken,
        breaks_with_state, pl_log, pl_lin, breaks, exposure, S_broken, tail_breaks, tail_exposure,
        life_sum, life_log, life_lin, life_young;
  };

  void build_layout();
  std::size_t block_of(double time) const;
  bool in_window(double time) const;
  void add_break(double birth_time, double time);
  /// Adds the exact exposure of a contact born at b over [s, e] to bins and blocks.
  void add_exposure(double b, double s, double e);
  /// Calls add(block sums, age_lo, age_hi) for each piece of [s, e] in one time block (the
  /// first and last blocks extend to -inf and +inf); ages are times minus b.
  template <class Add> void split_by_block(double b, double s, double e, Add&& add);
  std::vector<Dataset> derive(const std::vector<double>& sums) const;
  TailFit fit(std::size_t n_field, std::size_t value_field, bool hazard) const;

  AgeStatisticsSettings settings_;
  Histogram log_, lin_;         ///< presentation binnings (edges only; counts live in the blocks)
  Binning log_bins_, lin_bins_; ///< of log_, lin_
  Layout layout_;
  Offsets o_{};
  std::vector<std::vector<double>> blocks_;

  double volume_ = 0.0, shear_rate_ = 0.0;
  std::size_t particles_ = 0;
  int replicas_ = 1;
  bool initialised_ = false, open_ = false, finished_ = false;
  double t0_ = 0.0, t1_ = 0.0, current_ = 0.0;
  double next_ = 0.0;       ///< time of the next due sample
  double last_event_ = 0.0; ///< time of the last event counted
  std::size_t current_block_ = 0, instants_ = 0;
  std::vector<double> stress_ages_;     ///< settings' stress ages plus 1/gamma_dot
  std::vector<double> survivor_births_; ///< birth times of the contacts of the last sample
};

} // namespace enduring::dem::stats
