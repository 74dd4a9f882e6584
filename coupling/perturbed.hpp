// The slow relaxation rates of Eqs. 24-25 measured on a DEM run at perturbed rest: a run that
// stops and then kicks (Sec. IV's environmental perturbations) with the contact-age statistics
// accumulated over the perturbed segment (docs/theory.md 10.8).
//
// Eq. 24 says that at perturbed rest a contact of age a breaks at 1/tau = c_p / a, whatever its
// age. The statistics give, per bin of the age partition, the breaks by age at break B_k and the
// exact contact-time spent in the bin E_k (docs/hdf5.md), so B_k is a Poisson count with mean
// E_k <1/a>_k h(a) for a hazard h. Eq. 28 gives the decay of the stress, c_l = c_p - c_f, and the
// run's stress series measures it; c_f follows as c_p - c_l.
#pragma once

#include <string>
#include <vector>

namespace enduring::law {

/// One age bin of the hazard measurement.
struct HazardBin {
  double lo = 0, hi = 0; ///< the bin's ages [lo, hi)
  /// 1/<1/a> over the bin's exposure, for an exposure density ~ a^beta inside the bin with
  /// beta from the neighbouring bins' mean densities (the density itself is not stored;
  /// docs/theory.md 10.8).
  double a_eff = 0;
  double breaks = 0, exposure = 0;
  double rate = 0, rate_error = 0; ///< B/E and its Poisson error sqrt(max(B, 1))/E
};

/// The three hazard models fitted to the bins by Poisson maximum likelihood.
struct HazardFit {
  std::vector<HazardBin> bins; ///< closed bins with lo >= a_min and exposure > 0
  /// Eq. 24, h = c_p / a: c_p = sum B / sum(E / a_eff), error c_p / sqrt(sum B).
  double c_p = 0, c_p_error = 0;
  /// h = A a^-alpha (Eq. 24 is alpha = 1; age-independent rates, alpha = 0): the exponent
  /// with its error from the Fisher information.
  double exponent = 0, exponent_error = 0;
  /// h = r, age-independent.
  double constant_rate = 0;
  /// Pearson chi^2 of each model and its degrees of freedom (bins - parameters).
  double chi2_c_p = 0, chi2_power = 0, chi2_constant = 0;
  int dof_c_p = 0, dof_power = 0, dof_constant = 0;
  double total_breaks = 0;
};

/// Fits the models to the bins of [edges[k], edges[k+1]) with lo >= a_min (the last, open bin
/// is left out). Throws InputError when fewer than two bins have breaks.
HazardFit fit_hazard(const std::vector<double>& edges, const std::vector<double>& breaks,
                     const std::vector<double>& exposure, double a_min);

/// The perturbed-rest datum of a run file: the hazard fit of its /age_statistics over ages
/// >= a_min, and c_l from its stress series (Eq. 28: ln sigma_xz = A - c_l ln((t - t_s)/(t_b -
/// t_s)) over the perturb segment, t_s the start of the stop before it, t_b the perturb
/// segment's start). c_l's error is the regression's (samples taken as independent: a lower
/// bound when they are correlated).
struct PerturbedRest {
  HazardFit hazard;
  double c_l = 0, c_l_error = 0;
  double c_f = 0, c_f_error = 0; ///< c_p - c_l (Eq. 28's c_l = c_p - c_f)
  double t_s = 0, t_b = 0, t_end = 0;
};
/// Throws InputError (one line naming what is missing) for a file without /age_statistics
/// (spectrum/breaks, spectrum/exposure, age_partition/edges), the stress series or a schedule
/// with a stop followed by a perturb segment.
PerturbedRest read_perturbed_rest(const std::string& path, double a_min);

/// One line for law.prm's comment: the values with their errors and the file.
std::string perturbed_rest_summary(const PerturbedRest& r, const std::string& path);
/// The fit report's lines: per bin a_eff, breaks, h a_eff (constant under Eq. 24), and each
/// model's chi^2 / dof.
std::string perturbed_rest_report(const PerturbedRest& r);

} // namespace enduring::law
