// Presentation histograms (linear or logarithmic bins) normalised as probability densities.
// Separate from the age partition, which carries the physics totals.
#pragma once

#include <cmath>
#include <cstddef>
#include <vector>

namespace enduring {

class Histogram {
public:
  enum class Scale { linear, log };
  Histogram() = default;
  /// bins equal bins between lo and hi (for log: equal in ln, lo > 0).
  Histogram(Scale scale, double lo, double hi, std::size_t bins)
      : scale_(scale), lo_(lo), hi_(hi), counts_(bins, 0.0) {}

  std::size_t size() const { return counts_.size(); }
  double edge(std::size_t i) const {
    const double f = static_cast<double>(i) / static_cast<double>(counts_.size());
    return scale_ == Scale::linear ? lo_ + f * (hi_ - lo_) : lo_ * std::pow(hi_ / lo_, f);
  }
  double width(std::size_t i) const { return edge(i + 1) - edge(i); }
  double centre(std::size_t i) const {
    return scale_ == Scale::linear ? 0.5 * (edge(i) + edge(i + 1))
                                   : std::sqrt(edge(i) * edge(i + 1));
  }
  /// Adds weight w at x; values outside [lo, hi) go to the under/overflow totals.
  void add(double x, double w = 1.0) {
    total_ += w;
    if (!(x >= lo_)) {
      underflow_ += w;
      return;
    }
    const double f =
        scale_ == Scale::linear ? (x - lo_) / (hi_ - lo_) : std::log(x / lo_) / std::log(hi_ / lo_);
    const auto i = static_cast<std::size_t>(f * static_cast<double>(counts_.size()));
    if (i >= counts_.size()) {
      overflow_ += w;
      return;
    }
    counts_[i] += w;
  }
  /// Density normalised by the total weight including under/overflow (so it integrates to
  /// the fraction of samples inside [lo, hi)).
  double density(std::size_t i) const {
    return total_ > 0 ? counts_[i] / (total_ * width(i)) : 0.0;
  }
  double count(std::size_t i) const { return counts_[i]; }
  double total() const { return total_; }
  double underflow() const { return underflow_; }
  double overflow() const { return overflow_; }
  Scale scale() const { return scale_; }
  double lo() const { return lo_; }
  double hi() const { return hi_; }
  void merge(const Histogram& o) {
    for (std::size_t i = 0; i < counts_.size(); ++i)
      counts_[i] += o.counts_[i];
    total_ += o.total_;
    underflow_ += o.underflow_;
    overflow_ += o.overflow_;
  }

private:
  Scale scale_ = Scale::linear;
  double lo_ = 0.0, hi_ = 1.0;
  std::vector<double> counts_;
  double total_ = 0.0, underflow_ = 0.0, overflow_ = 0.0;
};

} // namespace enduring
