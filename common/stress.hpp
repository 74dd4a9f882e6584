// The stress convention shared by dem/, coupling/ and fem/ (ARCHITECTURE.md, "Stress"):
//
//   sigma = (1/V) sum_contacts f_{a<-b} (x) (x_b - x_a)  -  (1/V) sum_particles m u (x) u
//
// tension positive; f_{a<-b} is the force on a from b, the branch vector points from a to b,
// each contact counted once; u are peculiar velocities. Pressure p = -tr(sigma)/3 > 0 in
// compression. The paper's particle-phase stress is sigma/theta_p (Eq. 12) and appears only
// where labelled. The contact part is kept as a full 3x3 tensor: with friction it is not
// symmetric.
//
// HDF5 layout (docs/hdf5.md): /stress/time [N], /stress/contact [N,3,3],
// /stress/kinetic [N,3,3]; both tensors are stored as their contributions to sigma, so that
// sigma = contact + kinetic (kinetic = -(1/V) sum m u u, negative on the diagonal).
#pragma once

#include "common/hdf5.hpp"
#include "common/tensor.hpp"

#include <string>
#include <vector>

namespace enduring {

struct StressSample {
  double time = 0.0;
  Mat3 contact = Mat3::Zero(); ///< contact part of sigma (not symmetric with friction)
  Mat3 kinetic = Mat3::Zero(); ///< kinetic part of sigma, -(1/V) sum m u u

  Mat3 total() const { return contact + kinetic; }
  double pressure() const { return pressure_of(total()); }
};

/// Kinetic contribution to sigma of one particle of mass m with peculiar velocity u in volume V.
inline Mat3 kinetic_stress(double m, const Vec3& u, double volume) {
  return -(m / volume) * u * u.transpose();
}

/// Appends stress samples to /stress in a run file, flushed as they grow.
class StressSeriesWriter {
public:
  /// Creates /stress with its datasets and attributes. units: e.g. "nondimensional (m=R=1)".
  StressSeriesWriter(const h5::Location& file, const std::string& units);
  /// Reopens an existing /stress group for appending (restart).
  static StressSeriesWriter reopen(const h5::Location& file);
  void append(const StressSample& s);
  hsize_t size() const { return time_.rows(); }
  /// Drops the samples from `rows` on (restart).
  void truncate(hsize_t rows) {
    time_.truncate(rows);
    contact_.truncate(rows);
    kinetic_.truncate(rows);
  }

private:
  StressSeriesWriter() = default;
  h5::Series time_, contact_, kinetic_;
};

/// Writes a whole stress series at once (used by point/couette and tests).
void write_stress_series(const h5::Location& file, const std::vector<StressSample>& samples,
                         const std::string& units);
/// Reads /stress; throws h5::Error naming the missing dataset.
std::vector<StressSample> read_stress_series(const h5::Location& file);

/// The sign-convention text stored as /stress@sign_convention.
extern const char* const stress_sign_convention;

} // namespace enduring
