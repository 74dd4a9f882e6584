// The quadrature-point material seen by the Couette cell: a law with per-point state, one
// step over a time increment with the velocity gradient held constant, and the consistent
// tangent for Newton's method. Plain C++/Eigen, no deal.II, so the same interface wraps the
// built-in verification material (fem/maxwell.hpp) and the age-spectrum law of coupling/.
//
// State protocol: every point state holds a committed state (end of the last converged time
// step) and a trial. step() always starts from the committed state and overwrites the trial,
// so Newton iterations may call it any number of times; commit() accepts the trial when the
// time step has converged, revert() discards it. advance() is step() + commit() in one, without
// the tangent. A material may keep the trial in scratch shared by all its points (the
// age-spectrum law does, to store one law state per point): then commit() accepts only the
// trial of the last step() of this material, and the cell commits through advance().
#pragma once

#include "common/tensor.hpp"

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace enduring::fem {

/// d sigma_ij / d L_kl stored at row 3 i + j, column 3 k + l.
using Tangent = Eigen::Matrix<double, 9, 9>;

/// A set of tangent columns: bit 3 k + l asks for d sigma / d L_kl.
using TangentColumns = std::uint16_t;
constexpr TangentColumns all_tangent_columns = 0x1ff;

/// Result of one material step: the symmetric stress at the end of the step and its
/// consistent tangent with respect to the velocity gradient.
struct MaterialResponse {
  Mat3 stress = Mat3::Zero();
  Tangent tangent = Tangent::Zero();
};

/// Per-point state of a material; created by Material::create_state().
class MaterialState {
public:
  virtual ~MaterialState() = default;
  virtual void commit() = 0;
  virtual void revert() = 0;
  /// The committed stress (symmetric, tension positive, common/stress.hpp convention).
  virtual Mat3 stress() const = 0;
  /// Appends the committed state to `out` exactly (checkpoints).
  virtual void save(std::vector<double>& out) const = 0;
  /// Reads what save() wrote from [in, end) into the committed and the trial state; returns
  /// the position after it. Throws std::runtime_error if the data do not fit.
  virtual const double* restore(const double* in, const double* end) = 0;
  /// Memory this point holds (the object and its heap buffers), in bytes.
  virtual std::size_t bytes() const = 0;
};

class Material {
public:
  virtual ~Material() = default;
  virtual std::unique_ptr<MaterialState> create_state() const = 0;
  /// One step of length dt from the committed state of `state`, with the velocity gradient
  /// L (L_ij = d v_i / d x_j in the material's local basis) constant over the step;
  /// `perturbed` switches on the environmental perturbations of a schedule's perturb segment
  /// (paper Sec. IV, Eqs. 24-25). Writes the trial state and returns its stress and
  /// d sigma / d L.
  virtual MaterialResponse step(MaterialState& state, const Mat3& L, double dt,
                                bool perturbed) const = 0;
  /// step() where only the tangent columns in `columns` are needed (the others may be left
  /// zero or computed anyway): a material whose tangent costs per column (the age-spectrum
  /// adapter's spin differences) skips the rest. Stress and trial are those of step().
  virtual MaterialResponse step(MaterialState& state, const Mat3& L, double dt, bool perturbed,
                                TangentColumns /*columns*/) const {
    return step(state, L, dt, perturbed);
  }
  /// The same step applied straight to the committed state (no tangent, no trial): what the
  /// cell does once a time step has converged. Returns the new committed stress.
  virtual Mat3 advance(MaterialState& state, const Mat3& L, double dt, bool perturbed) const {
    step(state, L, dt, perturbed);
    state.commit();
    return state.stress();
  }
  /// One line naming the law and its parameters (echoed into output files).
  virtual std::string describe() const = 0;
};

} // namespace enduring::fem
