// `enduring spectra RUN.h5 [--csv DATASET]`: a readable summary of the contact-age statistics of
// a run file (docs/hdf5.md), or one dataset of the file as CSV.
#pragma once

#include <ostream>
#include <string>
#include <vector>

namespace enduring::dem::stats {

/// args: the arguments after `spectra`. DATASET is a path inside the file; a relative path is
/// taken below /age_statistics. Throws InputError for a bad command line, a missing file, group
/// or dataset (naming it); returns the exit code.
int spectra_main(const std::vector<std::string>& args, std::ostream& out);
/// The same, printing to std::cout.
int spectra_main(const std::vector<std::string>& args);

/// Duration of a binary collision of two unit spheres (m = R = 1) under Eq. 8: exact for p = 1
/// (damped linear oscillator, reduced mass 1/2), and for p = 3/2 the undamped Hertz estimate at
/// the paper's relative speed 2 R gamma_dot (Sec. III).
double binary_collision_time(double kn, double exponent, double damping, double shear_rate);

} // namespace enduring::dem::stats
