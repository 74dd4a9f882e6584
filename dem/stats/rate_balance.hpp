// The steady-state comparison of the contact formation and breakage rates per particle (Fig. 7):
// their means over a window, the difference with its error, and the correlation of their
// fluctuations ("not only the mean values of the rates are the same, but their fluctuations also
// follow each other closely"). Input: the run driver's /series/time, formation_rate and
// breakage_rate, where row i holds the rates over (t_{i-1}, t_i].
#pragma once

#include <cstddef>
#include <vector>

namespace enduring::dem::stats {

struct Estimate {
  double value = 0.0, error = 0.0; ///< value and its jackknife standard error
};

struct RateBalance {
  Estimate formation, breakage; ///< time-weighted means over the window
  Estimate difference;          ///< formation - breakage (0 within errors when steady)
  Estimate correlation;         ///< correlation of the two rates' fluctuations across rows
  std::size_t rows = 0;         ///< rows inside the window
};

/// Rows with (t_{i-1}, t_i] inside [t0, t1], weighted by t_i - t_{i-1}; errors from `blocks`
/// equal time blocks of [t0, t1].
RateBalance rate_balance(const std::vector<double>& time, const std::vector<double>& formation,
                         const std::vector<double>& breakage, double t0, double t1, int blocks);

} // namespace enduring::dem::stats
