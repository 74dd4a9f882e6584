// Checkpoints of `enduring dem`: everything a run needs to continue bit-identically (the
// engine's Simulation::Checkpoint, the statistics accumulator, the driver's position in its
// sampling plan) in one HDF5 file FILE.ckpt, written as FILE.ckpt.part and renamed, so a
// checkpoint is either complete or absent.
#pragma once

#include "dem/simulation.hpp"
#include "dem/stats/age_statistics.hpp"

#include "common/hdf5.hpp"

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace enduring::dem {

/// Where the driver is in its plan of samples, snapshots and statistics samples.
struct DriverState {
  std::uint64_t next_sample = 1; ///< index k of the next time-series sample (time k x interval)
  std::size_t next_snapshot = 0;
  std::uint64_t next_statistics = 0;
  std::size_t rows = 0;       ///< time-series rows written
  std::size_t snapshots = 0;  ///< snapshot groups written
  std::size_t next_state = 0; ///< index of the next Output/State times entry
  double last_time = 0.0;     ///< time of the last sample (for the rates)
  std::uint64_t last_formed = 0, last_broken = 0;
  std::vector<std::pair<double, std::string>> vtus; ///< the .pvd record
};

std::string checkpoint_file(const std::string& run_file);

/// Writes the checkpoint of a run. resolved: the run's resolved parameters (checked on restart).
/// extra, if given, adds to the file before it is committed (the branch states of state.hpp).
void write_checkpoint(const std::string& file, const std::string& resolved,
                      const Simulation::Checkpoint& sim, const DriverState& driver,
                      const stats::AgeStatistics* statistics,
                      const std::function<void(h5::File&)>& extra = nullptr);

struct LoadedCheckpoint {
  Simulation::Checkpoint sim;
  DriverState driver;
  std::unique_ptr<stats::AgeStatistics> statistics;
};

/// Reads a checkpoint; throws InputError if it is missing or was written for other parameters.
LoadedCheckpoint read_checkpoint(const std::string& file, const std::string& resolved);
/// Reads any file written by write_checkpoint, without checking its parameters.
LoadedCheckpoint read_checkpoint_file(const std::string& file);

} // namespace enduring::dem
