// The age-spectrum law of coupling/ (enduring::law::Law) at the Couette cell's quadrature
// points, through the material interface of fem/material.hpp.
//
// Frames: the cell hands the law the velocity gradient in the co-rotating local basis
// (e_r, e_theta, e_z) (fem/README.md). New contacts are born in the flow frame whose columns
// are the flow, vorticity and gradient directions, (e_theta, e_z, e_r) in that basis: the
// directions of the azimuthal shear d u_theta / dr. (Where d u_theta / dz is not small, near a
// no-slip bottom, the gradient direction tilts towards e_z; the birth frame stays this one.)
//
// Memory: each point stores one law state (its committed cohorts) and its stress; the trial of
// a Newton iteration and the probes of the tangent live in scratch shared by all points, and the
// cell commits a converged step with advance() (one law step in place, no tangent).
//
// Tangent: the law gives d sigma / d D at fixed W (Mandel 6x6); the spin part d sigma / d W,
// which the Jaumann rotation makes non-zero in shear, is added by forward differences in the
// three spin directions (rotation-angle increment 1e-8), so Newton keeps its convergence rate.
#pragma once

#include "coupling/law.hpp"
#include "fem/material.hpp"

namespace enduring::fem {

class AgeSpectrumMaterial : public Material {
public:
  /// Every point starts from the law's empty state.
  explicit AgeSpectrumMaterial(law::Parameters p);
  /// Every point starts from `initial` (its flow frame is replaced by couette_flow_frame()).
  AgeSpectrumMaterial(law::Parameters p, law::State initial);
  /// (e_theta, e_z, e_r) as columns in the local basis (e_r, e_theta, e_z).
  static Mat3 couette_flow_frame();

  std::unique_ptr<MaterialState> create_state() const override;
  MaterialResponse step(MaterialState& state, const Mat3& L, double dt,
                        bool perturbed) const override;
  /// d sigma / d D comes whole from the law; d sigma / d W costs one more law step per spin
  /// direction, done only for the directions (k, l) that `columns` needs (L_kl or L_lk).
  MaterialResponse step(MaterialState& state, const Mat3& L, double dt, bool perturbed,
                        TangentColumns columns) const override;
  /// In place on the committed state: one law step, no tangent.
  Mat3 advance(MaterialState& state, const Mat3& L, double dt, bool perturbed) const override;
  std::string describe() const override;
  const law::Law& law() const { return law_; }
  /// Memory held once per material (the law's tables and the scratch states), in bytes.
  std::size_t shared_bytes() const;

  /// What all points share: the trial of the last step() and the spin-difference probe.
  struct Scratch {
    law::State trial, probe;
    Mat3 trial_stress = Mat3::Zero();
    const MaterialState* owner = nullptr; ///< whose trial `trial` is
  };

private:
  law::Law law_;
  law::State initial_;
  /// One cell per rank, one thread: the points take turns.
  mutable Scratch scratch_;
};

} // namespace enduring::fem
