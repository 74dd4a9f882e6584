// Ensembles of independent replicas (MPI: one replica per rank, each with its own seed). The
// merged run file holds the replica mean of every time series in /series and /stress and its
// standard error (sample standard deviation / sqrt(R)) in /series_sem and /stress_sem; the
// replica files stay beside it. merge_replicas is the same code for a 2-rank run and for
// separately run 1-rank replicas.
#pragma once

#include <string>
#include <vector>

namespace enduring::dem {

/// Merges complete replica run files (same schedule, sample times and particle count) into
/// out (written as out.part, then renamed). Throws InputError if they do not match.
void merge_replicas(const std::vector<std::string>& replicas, const std::string& out);

/// The file name of replica r of out: STEM.replicaR.h5 beside it.
std::string replica_file(const std::string& out, int replica);

} // namespace enduring::dem
