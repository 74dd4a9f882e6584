// The age partition: one set of age-bin edges [0, a_1, ..., a_{K-1}, inf) shared by run
// files (dem/), the law (coupling/, law.prm) and reports. Per-bin totals (contacts per volume
// n_k, contact stress S_k) sum to the totals: sum_k n_k = n_c (Eq. 1), sum_k S_k = sigma_contact
// (Eq. 12 integrated over age). Presentation histograms (common/histogram.hpp) are separate.
#pragma once

#include "common/hdf5.hpp"
#include "common/tensor.hpp"

#include <string>
#include <vector>

namespace enduring {

class AgePartition {
public:
  AgePartition() = default;
  /// Interior edges a_1 < a_2 < ... (all > 0); the partition is [0, a_1, ..., inf).
  /// Throws InputError (key "Age partition/Edges") if they are not positive and increasing.
  explicit AgePartition(std::vector<double> interior_edges);
  /// The project default: 0, 1e-3, 3e-3, 1e-2, 3e-2, 0.1, 0.3, 1, 2, 3, 4, 6, 8, 12, 16, 20, inf.
  static AgePartition standard();
  /// Parses a comma-separated list of interior edges.
  static AgePartition parse(const std::string& text,
                            const std::string& key = "Age partition/Edges");

  std::size_t size() const { return interior_.size() + 1; } ///< number of bins
  double lower(std::size_t k) const { return k == 0 ? 0.0 : interior_[k - 1]; }
  double upper(std::size_t k) const; ///< inf for the last bin
  /// Index of the bin that holds age a >= 0 (bins are [lower, upper)).
  std::size_t bin_of(double age) const;
  const std::vector<double>& interior_edges() const { return interior_; }
  /// All edges including 0 and inf.
  std::vector<double> edges() const;
  std::string to_string() const;

  /// Writes /<group>/edges (with inf as the last edge) and reads it back.
  void write(const h5::Location& where, const std::string& group = "age_partition") const;
  static AgePartition read(const h5::Location& where, const std::string& group = "age_partition");

  bool operator==(const AgePartition& o) const { return interior_ == o.interior_; }

private:
  std::vector<double> interior_;
};

/// Per-bin totals on an age partition.
struct AgeTotals {
  std::vector<double> n; ///< contacts per volume in each bin
  std::vector<Mat3> S;   ///< contact stress carried by each bin (common/stress.hpp convention)

  explicit AgeTotals(std::size_t bins = 0) : n(bins, 0.0), S(bins, Mat3::Zero()) {}
  std::size_t size() const { return n.size(); }
  double total_n() const;
  Mat3 total_S() const;
  void add(std::size_t bin, double dn, const Mat3& dS) {
    n[bin] += dn;
    S[bin] += dS;
  }
  /// Writes /<group>/n [K] and /<group>/S [K,3,3].
  void write(const h5::Location& where, const std::string& group) const;
  static AgeTotals read(const h5::Location& where, const std::string& group);
};

} // namespace enduring
