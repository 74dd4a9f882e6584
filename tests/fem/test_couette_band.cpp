// The shear-band width measured on the finite-element field (CouetteCell::shear_band_width)
// converges under refinement: the measure of validation case 11 ("it counts only if
// converged") tested where the band is known.
//
// 1. Newtonian profile (linear Maxwell, quasi-static planar annulus, Wi ~ 1e-4): at every step
//    u is the Newtonian Couette profile, |gamma| = 2 |B| / r^2, so |gamma| falls to 0.1 of its
//    wall value at r_10 = R_i sqrt(10): the width is R_i (sqrt(10) - 1) exactly. The width
//    error is the pointwise error of gamma_h at r_10 and at the wall (divided by the slope of
//    |gamma|), O(h^p) for FE_Q(p): observed order ~p on halving h. The same FE field sampled
//    at profile points (the free function shear_band_width, the measure case 11 used before)
//    takes the maximum at the first point, not at the wall: its error stalls at the sampling
//    (the negative control that shows why the measure must work on the FE field). On several
//    ranks the width equals the one-rank width (the search spans the ranks' cells).
// 2. Bingham band (the plateau law tau = c_s / gamma_eq of Eq. 23 plus a dashpot eta, the
//    closed form of fem/README.md, "Localization"): the band width under radial subdivision
//    1, 2, 4, 8 converges: the successive changes shrink (positive observed order) and the
//    finest width is within 2% of the closed form. The remaining 1.4% (measured) is not a
//    spatial error: it does not change under refinement (the wall-refinement study saw the
//    same), so Richardson's extrapolation does not remove it; it is the time-dependent run's
//    (dt = 0.05, 6 time units of start-up) distance from the steady closed form.
#include "fem/couette_cell.hpp"
#include "fem/maxwell.hpp"
#include "fem/viscous_material.hpp"
#include "tests/fem/bingham_band.hpp"
#include "tests/fem/mpi_scratch.hpp"

#include <deal.II/base/convergence_table.h>

#include <gtest/gtest.h>

#include <cmath>
#include <iostream>

using namespace enduring;
using namespace enduring::fem;
using enduring::fem::test::root;

namespace {

// Richardson's estimate from three widths at h, h/2, h/4: observed order, extrapolated width.
struct Richardson {
  double order, extrapolated;
};
Richardson richardson(double w0, double w1, double w2) {
  const double order = std::log2(std::abs(w1 - w0) / std::abs(w2 - w1));
  return {order, w2 + (w2 - w1) / (std::pow(2.0, order) - 1.0)};
}

} // namespace

TEST(CouetteBand, WidthConvergesAtTheFEOrderOnTheNewtonianProfile) {
  const double Ri = 1.0, Ro = 4.0, exact = Ri * (std::sqrt(10.0) - 1.0);
  for (unsigned degree : {1u, 2u}) {
    dealii::ConvergenceTable table;
    std::vector<double> fe_error, sampled_error;
    for (unsigned s : {1u, 2u, 4u, 8u, 16u}) {
      CellParameters p;
      p.inner_radius = Ri;
      p.outer_radius = Ro;
      p.height = 0.25;
      p.radial_cells = 3;
      p.radial_subdivisions = s;
      p.axial_cells = 1;
      p.degree = degree;
      p.bottom = BottomWall::free_slip;
      p.time_step = 0.1;
      p.drive =
          Schedule::parse("steady(rate=1e-4, duration=0.1)", DrivenQuantity::angular_velocity);
      MaxwellParameters m;
      CouetteCell cell(MPI_COMM_WORLD, p, std::make_shared<JaumannMaxwell>(m));
      while (!cell.finished())
        cell.step();
      const double w = cell.shear_band_width(0.5 * p.height, 0.1);
      if (s == 4) { // the same width on one rank (the search spans the ranks' cells)
        CouetteCell self(MPI_COMM_SELF, p, std::make_shared<JaumannMaxwell>(m));
        while (!self.finished())
          self.step();
        EXPECT_NEAR(self.shear_band_width(0.5 * p.height, 0.1), w, 1e-9 * exact);
      }
      const double w_sampled =
          shear_band_width(cell.radial_profile(0.5 * p.height, 300), 0.1, Ri, Ro);
      fe_error.push_back(std::abs(w - exact) / exact);
      sampled_error.push_back(std::abs(w_sampled - exact) / exact);
      table.add_value("radial cells", 3 * s);
      table.add_value("FE width error", fe_error.back());
      table.add_value("sampled width error", sampled_error.back());
    }
    for (const char* c : {"FE width error", "sampled width error"}) {
      table.set_scientific(c, true);
      table.evaluate_convergence_rates(c, dealii::ConvergenceTable::reduction_rate_log2);
    }
    if (root()) {
      std::cout << "band width on the Newtonian profile, p = " << degree << "\n";
      table.write_text(std::cout);
    }
    for (std::size_t k = 2; k + 1 < fe_error.size(); ++k)
      // Measured orders: p = 1: 1.31, 1.20, 0.74, 1.14 (the crossing falls on a staircase,
      // gamma_h piecewise ~constant); p = 2: 1.41, 1.71, 1.77, 1.88 (towards 2). The band is
      // +-0.35 on the last two halvings.
      EXPECT_NEAR(std::log2(fe_error[k] / fe_error[k + 1]), double(degree), 0.35)
          << "p = " << degree << ", level " << k;
    // The profile-point measure stalls (p = 2, where the FE error falls below the sampling's):
    // its last halving gains less than a factor 2 and it ends above the FE measure (measured:
    // 7.7e-3 vs 6.9e-4 at 48 cells, orders 0.66, 0.28 against 1.77, 1.88). With p = 1 the FE
    // error (O(h)) still dominates at 48 cells and both fall.
    if (degree == 2) {
      EXPECT_GT(sampled_error.back(), 0.5 * sampled_error[3]);
      EXPECT_LT(fe_error.back(), 0.2 * sampled_error.back());
    }
  }
}

TEST(CouetteBand, BinghamBandWidthConvergesToTheClosedForm) {
  // Bingham's planar Couette band (tests/fem/test_couette_units.cpp derives it):
  // sigma_rtheta = -A / r^2, |gamma| = (A / r^2 - sigma_y) / eta for R_i < r < r_c =
  // sqrt(A / sigma_y), Omega eta = A / 2 (R_i^-2 - r_c^-2) - sigma_y ln(r_c / R_i); the width
  // r_10 - R_i with A / r_10^2 - sigma_y = 0.1 (A / R_i^2 - sigma_y).
  const test::BinghamBand band = test::bingham_band();
  const double exact = band.width;
  const auto material = band.material;
  std::vector<double> widths;
  dealii::ConvergenceTable table;
  for (unsigned s : {1u, 2u, 4u, 8u}) {
    CellParameters p;
    p.height = 0.25;
    p.radial_cells = 8;
    p.radial_subdivisions = s;
    p.axial_cells = 1;
    p.radial_grading = 2.0;
    p.bottom = BottomWall::free_slip;
    p.time_step = 0.05;
    p.min_time_step = p.time_step / 1024;
    p.drive = Schedule::parse("steady(rate=0.5, duration=6)", DrivenQuantity::angular_velocity);
    CouetteCell cell(MPI_COMM_WORLD, p, material);
    while (!cell.finished())
      ASSERT_NO_THROW(cell.step()) << "t = " << cell.time() << ", subdivisions " << s;
    widths.push_back(cell.shear_band_width(0.5 * p.height, 0.1));
    table.add_value("radial cells", 8 * s);
    table.add_value("width", widths.back());
    table.add_value("error", std::abs(widths.back() / exact - 1));
  }
  table.set_precision("width", 8);
  table.set_scientific("error", true);
  table.evaluate_convergence_rates("error", dealii::ConvergenceTable::reduction_rate_log2);
  const Richardson r = richardson(widths[1], widths[2], widths[3]);
  if (root()) {
    std::cout << "Bingham band width (closed form " << exact << ")\n";
    table.write_text(std::cout);
    std::cout << "Richardson from the three finest: order " << r.order << ", extrapolated "
              << r.extrapolated << " (error " << r.extrapolated / exact - 1 << ")\n";
  }
  for (std::size_t k = 1; k + 1 < widths.size(); ++k)
    EXPECT_LT(std::abs(widths[k + 1] - widths[k]), std::abs(widths[k] - widths[k - 1]))
        << "level " << k;
  EXPECT_GT(r.order, 0.5);
  EXPECT_NEAR(widths.back(), exact, 0.02 * exact);
}
