// The age-spectrum law of coupling/ (enduring::law::Law) at the Couette cell's quadrature
// points, through the material interface of fem/material.hpp.
//
// Frames: the cell hands the law the velocity gradient in the co-rotating local basis
// (e_r, e_theta, e_z) (fem/README.md). New contacts are born in the flow frame whose columns
// are the flow, vorticity and gradient directions, (e_theta, e_z, e_r) in that basis: the
// directions of the azimuthal shear d u_theta / dr. (Where d u_theta / dz is not small, near a
// no-slip bottom, the gradient direction tilts towards e_z; the birth frame stays this one.)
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
  std::string describe() const override;
  const law::Law& law() const { return law_; }

private:
  law::Law law_;
  law::State initial_;
};

} // namespace enduring::fem
