#include "common/age_partition.hpp"

#include "common/error.hpp"
#include "common/text.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

namespace enduring {

AgePartition::AgePartition(std::vector<double> interior_edges)
    : interior_(std::move(interior_edges)) {
  for (std::size_t i = 0; i < interior_.size(); ++i) {
    const bool ok = std::isfinite(interior_[i]) && interior_[i] > 0.0 &&
                    (i == 0 || interior_[i] > interior_[i - 1]);
    if (!ok) {
      std::ostringstream v;
      v << interior_[i];
      throw InputError("Age partition/Edges", v.str(),
                       "edges must be finite, positive and strictly increasing (edge " +
                           std::to_string(i + 1) + ")");
    }
  }
}

AgePartition AgePartition::standard() {
  return AgePartition(
      {1e-3, 3e-3, 1e-2, 3e-2, 0.1, 0.3, 1.0, 2.0, 3.0, 4.0, 6.0, 8.0, 12.0, 16.0, 20.0});
}

AgePartition AgePartition::parse(const std::string& text, const std::string& key) {
  const std::vector<double> e =
      parse_number_list(text, key, "a comma-separated list of positive increasing ages");
  try {
    return AgePartition(e);
  } catch (const InputError& err) {
    throw InputError(key, text, err.allowed());
  }
}

double AgePartition::upper(std::size_t k) const {
  return k < interior_.size() ? interior_[k] : std::numeric_limits<double>::infinity();
}

std::size_t AgePartition::bin_of(double age) const {
  return static_cast<std::size_t>(std::upper_bound(interior_.begin(), interior_.end(), age) -
                                  interior_.begin());
}

std::vector<double> AgePartition::edges() const {
  std::vector<double> e{0.0};
  e.insert(e.end(), interior_.begin(), interior_.end());
  e.push_back(std::numeric_limits<double>::infinity());
  return e;
}

std::string AgePartition::to_string() const {
  std::ostringstream o;
  o.precision(17);
  for (std::size_t i = 0; i < interior_.size(); ++i)
    o << (i ? ", " : "") << interior_[i];
  return o.str();
}

void AgePartition::write(const h5::Location& where, const std::string& group) const {
  h5::Location g = where.group(group);
  g.write("edges", edges());
  g.attr("description", "age-bin edges [0, a_1, ..., inf); bin k is [edges[k], edges[k+1])");
  g.attr("units", "time (code units)");
}

AgePartition AgePartition::read(const h5::Location& where, const std::string& group) {
  auto e = where.open_group(group).read<double>("edges");
  if (e.size() < 2 || e.front() != 0.0 || !std::isinf(e.back()))
    throw h5::Error("HDF5: /" + group + "/edges is not of the form [0, ..., inf)");
  return AgePartition(std::vector<double>(e.begin() + 1, e.end() - 1));
}

double AgeTotals::total_n() const {
  double s = 0.0;
  for (double v : n)
    s += v;
  return s;
}

Mat3 AgeTotals::total_S() const {
  Mat3 s = Mat3::Zero();
  for (const auto& m : S)
    s += m;
  return s;
}

void AgeTotals::write(const h5::Location& where, const std::string& group) const {
  h5::Location g = where.group(group);
  g.write("n", n);
  std::vector<double> flat(9 * S.size());
  for (std::size_t k = 0; k < S.size(); ++k)
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j)
        flat[9 * k + 3 * i + j] = S[k](i, j);
  g.write("S", flat, {static_cast<hsize_t>(S.size()), 3, 3});
}

AgeTotals AgeTotals::read(const h5::Location& where, const std::string& group) {
  h5::Location g = where.open_group(group);
  auto n = g.read<double>("n");
  auto flat = g.read<double>("S");
  if (flat.size() != 9 * n.size())
    throw h5::Error("HDF5: /" + group + ": n and S differ in length");
  AgeTotals t(n.size());
  t.n = n;
  for (std::size_t k = 0; k < n.size(); ++k)
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j)
        t.S[k](i, j) = flat[9 * k + 3 * i + j];
  return t;
}

} // namespace enduring
