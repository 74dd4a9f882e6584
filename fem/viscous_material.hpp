// A Newtonian dashpot in parallel with a quadrature-point material (Kelvin-Voigt):
//   sigma = sigma_material + 2 eta D,   D = sym(L),
// with the tangent d(2 eta D)_ij / d L_kl = eta (delta_ik delta_jl + delta_il delta_jk).
//
// What it is for (fem/README.md, "Localization"): a flow curve with a rate-independent plateau
// (the long-age closure tau = c_s / gamma_eq, Eq. 23) or a mild rate weakening makes the
// quasi-static incremental problem singular or non-elliptic where the law reaches it (the
// tangent d sigma_rtheta / d gamma ~ 0 or < 0): the band has no width to select. A dashpot in
// parallel adds 2 eta to the tangent per unit rate and eta gamma to the flow curve, which
// makes the plateau Bingham's (a band with a closed form, tested) and removes rate weakening
// down to gamma ~ |d sigma / d ln gamma| / eta. The physical dashpot is the DEM's: the contact
// dampers of the young (colliding) contacts, whose stress at fixed structure is proportional to
// the strain rate. eta = 0 is the plain material. Case 11 uses inertia instead (README).
#pragma once

#include "fem/material.hpp"

#include <memory>

namespace enduring::fem {

class ViscousMaterial : public Material {
public:
  /// eta >= 0 (stress x time).
  ViscousMaterial(std::shared_ptr<const Material> inner, double viscosity);
  std::unique_ptr<MaterialState> create_state() const override;
  MaterialResponse step(MaterialState& state, const Mat3& L, double dt,
                        bool perturbed) const override;
  MaterialResponse step(MaterialState& state, const Mat3& L, double dt, bool perturbed,
                        TangentColumns columns) const override;
  Mat3 advance(MaterialState& state, const Mat3& L, double dt, bool perturbed) const override;
  std::string describe() const override;
  const Material& inner() const { return *inner_; }
  double viscosity() const { return eta_; }

private:
  std::shared_ptr<const Material> inner_;
  double eta_;
};

} // namespace enduring::fem
