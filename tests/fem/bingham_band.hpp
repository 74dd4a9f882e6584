// The plateau law with a dashpot (Bingham's fluid) and its planar Couette band in closed form,
// shared by the band tests of tests/fem/test_couette_units.cpp and test_couette_band.cpp.
//
// The plateau law (Maxwell, tau = c_s / gamma_eq, Eq. 23) has the steady stress G c_s / (1 +
// c_s^2) at any rate; with the dashpot eta the flow curve is sigma = sigma_y + eta |gamma|, and
// the steady planar Couette flow has sigma_rtheta = -A / r^2, a band R_i < r < r_c =
// sqrt(A / sigma_y) with |gamma| = (A / r^2 - sigma_y) / eta, rest outside; Omega = int |gamma| /
// r dr over the band fixes A: Omega eta = A / 2 (R_i^-2 - r_c^-2) - sigma_y ln(r_c / R_i). The band
// width of fem/README.md (|gamma| down to 0.1 of its wall value) is r_10 - R_i with
// A / r_10^2 - sigma_y = 0.1 (A / R_i^2 - sigma_y).
#pragma once

#include "fem/maxwell.hpp"
#include "fem/viscous_material.hpp"

#include <cmath>
#include <memory>

namespace enduring::fem::test {

struct BinghamBand {
  double c_s = 0.5, G = 1.0, eta = 0.1, omega = 0.5, Ri = 1.0;
  std::shared_ptr<ViscousMaterial> material;
  double sigma_y = 0.0, x = 0.0, A = 0.0; ///< x = r_c / R_i
  double width = 0.0;                     ///< r_10 - R_i
};

inline BinghamBand bingham_band() {
  BinghamBand b;
  MaxwellParameters m;
  m.shear_modulus = b.G;
  m.relaxation = MaxwellParameters::Relaxation::rate;
  m.c_s = b.c_s;
  b.material = std::make_shared<ViscousMaterial>(std::make_shared<JaumannMaxwell>(m), b.eta);
  const double sy = b.G * b.c_s / (1 + b.c_s * b.c_s);
  // x from Omega eta = sigma_y (x^2 - 1) / 2 - sigma_y ln x (bisection).
  double lo = 1.0, hi = 2.0;
  for (int i = 0; i < 200; ++i) {
    const double x = 0.5 * (lo + hi);
    (sy * (x * x - 1) / 2 - sy * std::log(x) < b.omega * b.eta ? lo : hi) = x;
  }
  b.sigma_y = sy;
  b.x = 0.5 * (lo + hi);
  b.A = sy * b.x * b.x * b.Ri * b.Ri;
  b.width = std::sqrt(b.A / (sy + 0.1 * (b.A / (b.Ri * b.Ri) - sy))) - b.Ri;
  return b;
}

} // namespace enduring::fem::test
