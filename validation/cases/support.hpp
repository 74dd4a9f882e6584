// Helpers shared by the case drivers: running `enduring` itself (under MPI for ensembles) and
// replica statistics.
#pragma once

#include "validation/case.hpp"

#include <string>
#include <vector>

namespace enduring::validation {

/// Runs this program with args (as a subprocess; under mpiexec with `ranks` ranks if > 1).
/// Throws std::runtime_error with the log file's name if it fails.
void run_enduring(const std::vector<std::string>& args, int ranks, const std::string& log);

/// Mean and standard error (sample standard deviation / sqrt(n)) of replica values.
Measurement replica_mean(const std::vector<double>& values);

} // namespace enduring::validation
