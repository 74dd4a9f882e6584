// The built-in verification material: a single-cohort Jaumann-Maxwell law
//
//   sigma° = 2 G D - sigma / tau,   sigma° = d sigma/dt - W sigma + sigma W   (Eqs. 19-22)
//
// with D = sym(L), W = skew(L) and either a constant relaxation time tau or the long-age
// closure tau = c_s / gamma_eq of Eq. (23), gamma_eq = sqrt(2 D:D + gamma_0^2) regularised by
// gamma_0 > 0. It is the isotropic single-cohort limit of the age-spectrum law and has closed
// forms in the Couette cell (steady viscometric flow, the linear torque law, exponential
// relaxation), which is what the cell is verified against.
//
// One step over dt with L constant: a Strang splitting of the exact rotation and the exact
// relaxation, both in closed form,
//
//   sigma_{n+1} = a Q sigma_n Q^T + 2 G tau (1 - a) Q_h D Q_h^T,   a = exp(-dt/tau),
//
// where Q_h = cay(W dt/2) = (I - W dt/4)^{-1} (I + W dt/4) is the exactly orthogonal Cayley
// (Hughes-Winget) half-step rotation and Q = Q_h Q_h. Rigid spin therefore rotates the stress
// without changing its invariants, and with L = 0 the stress decays by exactly a per step for
// any dt. The splitting is second order in dt. The consistent tangent d sigma_{n+1} / d L
// (including the spin and, for Eq. 23, the rate dependence of tau) is exact: it is computed by
// forward-mode automatic differentiation of the same update.
#pragma once

#include "fem/material.hpp"

namespace enduring::fem {

struct MaxwellParameters {
  enum class Relaxation { constant, rate };
  double shear_modulus = 1.0; ///< G
  Relaxation relaxation = Relaxation::constant;
  double relaxation_time = 1.0;      ///< tau (constant)
  double c_s = 1.0;                  ///< tau gamma_eq = c_s (Eq. 23)
  double regularization_rate = 1e-6; ///< gamma_0 in gamma_eq = sqrt(2 D:D + gamma_0^2)
};

class JaumannMaxwell : public Material {
public:
  /// Throws InputError (keys under "Maxwell material/") for non-positive parameters.
  explicit JaumannMaxwell(const MaxwellParameters& p);
  std::unique_ptr<MaterialState> create_state() const override;
  /// Perturbations do not change this law.
  using Material::step;
  MaterialResponse step(MaterialState& state, const Mat3& L, double dt,
                        bool perturbed) const override;
  std::string describe() const override;
  const MaxwellParameters& parameters() const { return p_; }

private:
  MaxwellParameters p_;
};

} // namespace enduring::fem
