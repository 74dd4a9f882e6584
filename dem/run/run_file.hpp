// The DEM run file (docs/hdf5.md, "DEM run file"): resolved parameters and derived constants,
// the /stress series of common/, the /series group of scalar time series, and snapshots.
// Everything is appended as the run goes and flushed, so a killed run leaves a readable
// FILE.part.
#pragma once

#include "common/hdf5.hpp"
#include "common/stress.hpp"
#include "dem/simulation.hpp"
#include "dem/stats/age_statistics.hpp"

#include <map>
#include <memory>
#include <string>
#include <vector>

namespace enduring::dem {

/// Names of the scalar time series in /series, in order.
const std::vector<std::string>& series_names();

class RunFileWriter {
public:
  /// Creates FILE.part with /parameters, /constants and empty series.
  RunFileWriter(const std::string& path, const std::string& resolved_parameters,
                const Simulation& sim);
  /// Continues FILE.part from a checkpoint: rows and snapshots written after it are dropped.
  RunFileWriter(const std::string& path, std::size_t rows, std::size_t snapshots, double last_time,
                std::uint64_t last_formed, std::uint64_t last_broken);
  /// Appends one sample; formation/breakage rates are per particle per unit time over the
  /// interval since the previous sample: 2 x events / (N dt_sample).
  void sample(const Simulation& sim);
  /// Writes particle and contact data at the current time as /snapshots/NNNN.
  void snapshot(const Simulation& sim);
  /// Writes the contact-age statistics as /age_statistics (docs/hdf5.md).
  void write_statistics(const stats::AgeStatistics& s) { s.write(file_); }
  void flush() { file_.flush(); }
  /// Completes the file: FILE.part -> FILE.
  void commit() {
    series_.clear();
    stress_.reset();
    file_.commit();
  }
  const std::string& path() const { return file_.path(); }
  std::size_t samples() const { return rows_; }
  std::size_t snapshots() const { return snapshots_; }
  double last_time() const { return last_time_; }
  std::uint64_t last_formed() const { return last_formed_; }
  std::uint64_t last_broken() const { return last_broken_; }

private:
  h5::File file_;
  std::unique_ptr<StressSeriesWriter> stress_;
  std::map<std::string, h5::Series> series_;
  std::unique_ptr<h5::Series> dashpot_; ///< series/sigma_contact_dashpot
  std::size_t rows_ = 0, snapshots_ = 0;
  double last_time_ = 0.0;
  std::uint64_t last_formed_ = 0, last_broken_ = 0;
};

/// Writes /stress and /series of a run file as CSV (one row per sample).
void export_series_csv(const std::string& run_file, const std::string& csv_file);

} // namespace enduring::dem
