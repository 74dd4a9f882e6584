// The materials' unit conversion (fem/law_units.hpp) and `enduring couette` in SI with an SI
// LAW.prm. The law is invariant under a change of units when every dimensional parameter is
// converted with its dimension: the SI law driven by the SI velocity gradient and time step
// gives the SI stress. Tested at a material point (to round-off, with a negative control per
// converted field: leaving any one of them unconverted breaks the invariance) and in the cell
// (the SI run's torque history, converted back, equals the nondimensional run's to solver
// tolerance; a law converted with another time unit does not).
#include "fem/couette_cell.hpp"
#include "fem/couette_main.hpp"
#include "fem/law_units.hpp"
#include "fem/maxwell.hpp"
#include "fem/viscous_material.hpp"
#include "tests/fem/bingham_band.hpp"
#include "tests/fem/mpi_scratch.hpp"

#include "common/error.hpp"
#include "common/hdf5.hpp"
#include "coupling/law_prm.hpp"
#include "tests/coupling/law_fixtures.hpp"

#include <deal.II/base/mpi.h>

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <functional>
#include <iostream>
#include <sstream>

using namespace enduring;
using namespace enduring::fem;
using enduring::fem::test::root;
using enduring::fem::test::ScratchDir;
using units::Quantity;

namespace {

// The full law (fabric per bin, Eq. 23 long ages, slow rates, formation with onset stress)
// with every dimensional parameter made to matter: a formation rate at rest, a fractional
// formation exponent, collisional pressure rates, a minimum shear rate that sets the long-age
// relaxation at rest.
law::Parameters test_law() {
  law::Parameters p = law::testing::full_law();
  p.formation_rest = 0.5;
  p.formation_exponent = 0.6;
  p.shear_rate_min = 0.05;
  p.pressure_rate.assign(p.bins(), 0.0);
  for (std::size_t k = 0; k < p.bins(); ++k)
    p.pressure_rate[k] = 0.002 * static_cast<double>(k + 1);
  p.viscosity = 0.05; // contact dashpots (docs/theory.md 3.3a)
  // Rate-dependent short rates (3.2), with negative slopes held above a limit rate the shear
  // steps exceed (gamma_dot_eq ~ 0.3).
  p.population_rate_slope = {0.0, 100.0, -50.0, 20.0, 5.0, -5.0, 3.0};
  p.stress_rate_slope = {10.0, 200.0, 30.0, -40.0, 8.0, -4.0, 1.0};
  p.slope_limit_rate = 0.1;
  // Rate-dependent stiffness (3.3b) with nodes around gamma_dot_eq ~ 0.3.
  p.stiffness_scale_fast.assign(p.bins(), 0.0);
  for (std::size_t k = 0; k < p.bins(); ++k)
    p.stiffness_scale_fast[k] = 2.0 + 0.1 * static_cast<double>(k);
  p.stiffness_rate_slow = 0.1;
  p.stiffness_rate_fast = 1.0;
  return p;
}

// A non-trivial scale (not the default, so that no factor happens to be 1). The time unit is
// a power of 2, 2^-7 s, so that times scale exactly in binary: the law's cohort merging is a
// discrete decision on birth times (floor((t - a) / slot) in Law::merge, where births fall on
// slot edges), and with a time unit like 7 ms the round-off of the scaled times flips some of
// those decisions, which moves the stress by ~2e-3 relative (measured): the law's own
// sensitivity to round-off, not a conversion error.
units::SIScale scale() {
  units::SIScale s;
  s.radius_m = 3e-4;
  s.density_kg_m3 = 1500.0;
  s.time_unit_s = 0.0078125;
  return s;
}

// Shear, a general gradient, then rest; the stress after every step.
std::vector<Mat3> history(const law::Parameters& p, double time_unit) {
  const law::Law law(p);
  law::State s = law.initial_state();
  Mat3 G;
  G << 0.05, 0.2, -0.1, 0.6, -0.1, 0.3, 0.1, -0.2, 0.05;
  std::vector<Mat3> out;
  for (int n = 0; n < 60; ++n) {
    const Mat3 L = n < 25 ? law::testing::shear(0.3) : n < 40 ? Mat3(0.4 * G) : Mat3::Zero();
    law.step(s, L / time_unit, 0.02 * time_unit, n >= 50);
    out.push_back(law.stress(s));
  }
  return out;
}

double worst_difference(const std::vector<Mat3>& si, const std::vector<Mat3>& code,
                        double stress_unit) {
  double worst = 0.0, norm = 0.0;
  for (std::size_t n = 0; n < code.size(); ++n) {
    worst = std::max(worst, (si[n] / stress_unit - code[n]).norm());
    norm = std::max(norm, code[n].norm());
  }
  return worst / norm;
}

} // namespace

TEST(LawUnits, RoundTripAndDimensionlessParametersUnchanged) {
  const law::Parameters p = test_law();
  const units::SIScale s = scale();
  const law::Parameters si = convert_law(p, s, UnitDirection::to_si);
  const law::Parameters back = convert_law(si, s, UnitDirection::to_code);
  EXPECT_EQ(si.c_s, p.c_s);
  EXPECT_EQ(si.c_p, p.c_p);
  EXPECT_EQ(si.c_f, p.c_f);
  EXPECT_EQ(si.formation_exponent, p.formation_exponent);
  EXPECT_EQ(si.tangential_ratio, p.tangential_ratio);
  EXPECT_EQ(si.population_rate_slope, p.population_rate_slope); // breaks per unit strain
  EXPECT_EQ(si.stress_rate_slope, p.stress_rate_slope);
  EXPECT_NEAR(si.slope_limit_rate * s.time_unit_s, p.slope_limit_rate, 1e-15);
  EXPECT_NEAR(si.stiffness_rate_fast * s.time_unit_s, p.stiffness_rate_fast, 1e-15);
  EXPECT_NEAR(back.stiffness_scale_fast[2] / p.stiffness_scale_fast[2], 1.0, 1e-15);
  EXPECT_TRUE(si.fabric == p.fabric);
  EXPECT_NEAR(si.partition.upper(0) / p.partition.upper(0), s.time_unit_s, 1e-15 * s.time_unit_s);
  EXPECT_NEAR(si.stiffness_scale[3] / p.stiffness_scale[3], s.unit(Quantity::energy),
              1e-15 * s.unit(Quantity::energy));
  for (std::size_t k = 0; k < p.bins(); ++k)
    EXPECT_NEAR(back.stiffness_scale[k], p.stiffness_scale[k], 1e-15 * p.stiffness_scale[k]);
  for (std::size_t k = 0; k + 1 < p.bins(); ++k) // the last edge is inf
    EXPECT_NEAR(back.partition.upper(k) / p.partition.upper(k), 1.0, 1e-15);
  EXPECT_NEAR(back.formation_coefficient / p.formation_coefficient, 1.0, 1e-14);
  EXPECT_NEAR(back.onset_stress(0, 0) / p.onset_stress(0, 0), 1.0, 1e-14);
  EXPECT_NEAR(si.viscosity / p.viscosity, s.unit(Quantity::energy) * s.time_unit_s,
              1e-15 * s.unit(Quantity::energy) * s.time_unit_s);
  EXPECT_NEAR(back.viscosity / p.viscosity, 1.0, 1e-14);
  // The Maxwell material: G a stress, tau a time.
  MaxwellParameters m;
  const MaxwellParameters ms = convert_maxwell(m, s, UnitDirection::to_si);
  EXPECT_NEAR(ms.shear_modulus, s.unit(Quantity::stress), 1e-15 * s.unit(Quantity::stress));
  EXPECT_NEAR(ms.relaxation_time, s.time_unit_s, 1e-15 * s.time_unit_s);
  EXPECT_EQ(ms.c_s, m.c_s);
}

TEST(LawUnits, StrainAgeStiffnessIsInvariantUnderTheConversion) {
  // The strain-age stiffness (3.3c): its reference rate converts as a rate, a cohort's strain is
  // dimensionless. Negative control: the reference rate left in code units.
  law::Parameters p = test_law();
  p.stiffness_scale_fast.clear();
  p.stiffness_strain_rate = 0.2; // the history's gamma_dot_eq ~ 0.3 crosses the edges
  p.unloading_per_strain.assign(p.bins(), 0.0); // per unit strain: dimensionless (3.3d)
  for (std::size_t k = 0; k < p.bins(); ++k)
    p.unloading_per_strain[k] = 1.0 + 0.5 * double(k % 3);
  const units::SIScale s = scale();
  const double stress_unit = s.unit(Quantity::stress);
  const std::vector<Mat3> code = history(p, 1.0);
  const law::Parameters si = convert_law(p, s, UnitDirection::to_si);
  EXPECT_NEAR(si.stiffness_strain_rate * s.time_unit_s, p.stiffness_strain_rate, 1e-15);
  EXPECT_EQ(si.unloading_per_strain, p.unloading_per_strain);
  const double err = worst_difference(history(si, s.time_unit_s), code, stress_unit);
  EXPECT_LT(err, 1e-12);
  law::Parameters wrong = si;
  wrong.stiffness_strain_rate = p.stiffness_strain_rate;
  const double e = worst_difference(history(wrong, s.time_unit_s), code, stress_unit);
  if (root())
    std::cout << "strain-age stiffness in SI: " << err << ", reference rate unconverted: " << e
              << "\n";
  EXPECT_GT(e, 1e-4);
}

TEST(LawUnits, StateConversionCarriesTheViscousStress) {
  // A state stepped in SI and converted to code units is the state stepped in code units: the
  // cohorts and the last step's viscous stress (3.3a), which is a stress.
  const law::Parameters p = test_law();
  const units::SIScale s = scale();
  const law::Law code(p), si(convert_law(p, s, UnitDirection::to_si));
  law::State a = code.initial_state(), b = si.initial_state();
  for (int n = 0; n < 30; ++n) {
    code.step(a, law::testing::shear(0.3), 0.02, false);
    si.step(b, law::testing::shear(0.3) / s.time_unit_s, 0.02 * s.time_unit_s, false);
  }
  const law::State back = convert_law_state(b, s, UnitDirection::to_code);
  ASSERT_GT(a.viscous.norm(), 0.0);
  EXPECT_LT((back.viscous - a.viscous).norm(), 1e-12 * a.viscous.norm());
  EXPECT_LT((code.stress(back) - code.stress(a)).norm(), 1e-12 * code.stress(a).norm());
  // Negative control: the viscous stress left in SI is off by the stress unit.
  law::State wrong = back;
  wrong.viscous = b.viscous;
  EXPECT_GT((wrong.viscous - a.viscous).norm(), 0.5 * a.viscous.norm());
}

TEST(LawUnits, LawIsInvariantUnderTheConversion) {
  const law::Parameters p = test_law();
  const units::SIScale s = scale();
  const double stress_unit = s.unit(Quantity::stress);
  const std::vector<Mat3> code = history(p, 1.0);
  const law::Parameters si = convert_law(p, s, UnitDirection::to_si);
  const double err = worst_difference(history(si, s.time_unit_s), code, stress_unit);
  if (root())
    std::cout << "law in SI vs code units: max |sigma_SI / unit - sigma| / max |sigma| " << err
              << "\n";
  EXPECT_LT(err, 1e-12); // round-off of the length and mass factors (6.6e-16 measured)
  // Negative controls: each converted field left in code units breaks the invariance.
  const std::vector<std::pair<const char*, std::function<void(law::Parameters&)>>> undo = {
      {"age partition", [&](law::Parameters& q) { q.partition = p.partition; }},
      {"population rates", [&](law::Parameters& q) { q.population_rate = p.population_rate; }},
      {"stress rates", [&](law::Parameters& q) { q.stress_rate = p.stress_rate; }},
      {"minimum shear rate", [&](law::Parameters& q) { q.shear_rate_min = p.shear_rate_min; }},
      {"stiffness scales", [&](law::Parameters& q) { q.stiffness_scale = p.stiffness_scale; }},
      {"pressure rates", [&](law::Parameters& q) { q.pressure_rate = p.pressure_rate; }},
      {"formation at rest", [&](law::Parameters& q) { q.formation_rest = p.formation_rest; }},
      {"formation coefficient (with time^beta)",
       [&](law::Parameters& q) {
         q.formation_coefficient *= std::pow(s.time_unit_s, -p.formation_exponent);
       }},
      {"onset stress", [&](law::Parameters& q) { q.onset_stress = p.onset_stress; }},
      {"contact viscosity", [&](law::Parameters& q) { q.viscosity = p.viscosity; }},
      {"slope limit rate", [&](law::Parameters& q) { q.slope_limit_rate = p.slope_limit_rate; }},
      {"fast stiffness scales",
       [&](law::Parameters& q) { q.stiffness_scale_fast = p.stiffness_scale_fast; }},
      {"stiffness node rates", [&](law::Parameters& q) {
         q.stiffness_rate_slow = p.stiffness_rate_slow;
         q.stiffness_rate_fast = p.stiffness_rate_fast;
       }}};
  for (const auto& [name, revert] : undo) {
    law::Parameters wrong = si;
    revert(wrong);
    const double e = worst_difference(history(wrong, s.time_unit_s), code, stress_unit);
    if (root())
      std::cout << "  " << name << " unconverted: " << e << "\n";
    EXPECT_GT(e, 1e-4) << name;
  }
}

namespace {

std::string write(const std::filesystem::path& file, const std::string& text) {
  if (root())
    std::ofstream(file) << text;
  MPI_Barrier(MPI_COMM_WORLD);
  return file.string();
}

std::string number(double v) {
  std::ostringstream o;
  o.precision(17);
  o << v;
  return o.str();
}

// The cell: R_i = 1, R_o = 2, H = 0.25, planar annulus, Q2 on 8 cells graded to the wall;
// shear at Omega = 0.1 for 0.2, stop for 0.1, dt = 0.02, a profile at the stop. In SI every
// length, time and rate converted with s.
std::string cell_prm(const units::SIScale* s) {
  const auto v = [&](Quantity q, double x) { return number(s ? s->to_si(q, x) : x); };
  std::ostringstream o;
  o << "subsection Geometry\n set Inner radius = " << v(Quantity::length, 1)
    << "\n set Outer radius = " << v(Quantity::length, 2)
    << "\n set Height = " << v(Quantity::length, 0.25) << "\nend\n"
    << "subsection Mesh\n set Radial cells = 8\n set Axial cells = 1\n set Radial grading = 2\n"
    << "end\nsubsection Boundary\n set Bottom = free-slip\nend\n"
    << "subsection Schedule\n set Units = " << (s ? "SI" : "nondimensional")
    << "\n set Segments = steady(rate=" << v(Quantity::rate, 0.1)
    << ", duration=" << v(Quantity::time, 0.2) << "); stop(duration=" << v(Quantity::time, 0.1)
    << ")\nend\nsubsection Time\n set Time step = " << v(Quantity::time, 0.02) << "\nend\n"
    << "subsection Output\n set Profile times = " << v(Quantity::time, 0.2)
    << "\n set Profile points = 20\n set Field interval = 0\n set CSV = false\nend\n";
  if (s)
    o << "subsection Units\n set System = SI\n set Law = SI\n set Particle radius = "
      << number(s->radius_m) << "\n set Solid density = " << number(s->density_kg_m3)
      << "\n set Time unit = " << number(s->time_unit_s) << "\nend\n";
  return o.str();
}

struct Histories {
  std::vector<double> wall, reaction, time, stress, band;
};

Histories read(const std::string& file) {
  const h5::File f = h5::File::open_read(file);
  return {f.read<double>("torque/wall"), f.read<double>("torque/reaction"),
          f.read<double>("torque/time"), f.read<double>("profiles/stress_rtheta"),
          f.read<double>("profiles/band_width")};
}

double worst_relative(const std::vector<double>& si, const std::vector<double>& code, double unit) {
  double worst = 0.0, norm = 0.0;
  for (std::size_t n = 0; n < code.size(); ++n) {
    worst = std::max(worst, std::abs(si.at(n) / unit - code[n]));
    norm = std::max(norm, std::abs(code[n]));
  }
  return worst / norm;
}

} // namespace

TEST(CouetteProgram, SILawAndCellGiveTheSameTorqueHistoryScaled) {
  const ScratchDir d("enduring_fem_test_");
  const law::Parameters p = test_law();
  const units::SIScale s = scale();
  const std::string out_code = (d / "code.h5").string(), out_si = (d / "si.h5").string(),
                    out_wrong = (d / "wrong.h5").string();
  EXPECT_EQ(couette_main({write(d / "code.prm", cell_prm(nullptr)), "--law",
                          write(d / "law.prm", law::to_prm(p)), "-o", out_code}),
            0);
  const std::string cell_si = write(d / "si.prm", cell_prm(&s));
  EXPECT_EQ(
      couette_main({cell_si, "--law",
                    write(d / "law_si.prm", law::to_prm(convert_law(p, s, UnitDirection::to_si))),
                    "-o", out_si}),
      0);
  // Negative control: the law converted with another time unit, read with this one.
  units::SIScale other = s;
  other.time_unit_s *= 1.5;
  EXPECT_EQ(couette_main({cell_si, "--law",
                          write(d / "law_wrong.prm",
                                law::to_prm(convert_law(p, other, UnitDirection::to_si))),
                          "-o", out_wrong}),
            0);
  MPI_Barrier(MPI_COMM_WORLD);
  if (!root())
    return;
  const Histories a = read(out_code), b = read(out_si), c = read(out_wrong);
  ASSERT_EQ(a.time.size(), 15u);
  ASSERT_EQ(b.time.size(), a.time.size());
  const double torque_unit = s.unit(Quantity::torque);
  const double wall = worst_relative(b.wall, a.wall, torque_unit);
  const double reaction = worst_relative(b.reaction, a.reaction, torque_unit);
  const double time = worst_relative(b.time, a.time, s.time_unit_s);
  const double stress = worst_relative(b.stress, a.stress, s.unit(Quantity::stress));
  const double band = worst_relative(b.band, a.band, s.radius_m);
  const double wrong = worst_relative(c.reaction, a.reaction, torque_unit);
  std::cout << "SI run vs nondimensional run: max relative torque difference (wall) " << wall
            << ", (reaction) " << reaction << "; profile stress " << stress << ", band " << band
            << "; law converted with another time unit: " << wrong << "\n";
  // Newton stops at |du| <= 1e-10 max |u|: the two runs' solutions differ by about that.
  EXPECT_LT(wall, 1e-8);
  EXPECT_LT(reaction, 1e-8);
  EXPECT_LT(time, 1e-14);
  EXPECT_LT(stress, 1e-8);
  EXPECT_LT(band, 1e-8);
  EXPECT_GT(wrong, 1e-2);
}

TEST(ViscousMaterial, DashpotInParallelTangentAndLinearTorqueLaw) {
  // sigma = sigma_Maxwell + 2 eta D: its tangent against central differences, and in the
  // quasi-static planar annulus at small Wi the linear torque law of fem/README.md with the
  // dashpot added, T(t) = K Omega [G tau (1 - e^{-t/tau}) + eta] under a constant Omega
  // (Kelvin-Voigt in parallel with Maxwell; the dashpot carries K eta Omega from the first
  // step on).
  MaxwellParameters m;
  const double eta = 0.7, G = 1.0, tau = 1.0;
  const auto material = std::make_shared<ViscousMaterial>(std::make_shared<JaumannMaxwell>(m), eta);
  auto s = material->create_state();
  Mat3 L;
  L << 0.05, 0.2, -0.1, 0.6, -0.1, 0.3, 0.1, -0.2, 0.05;
  for (int n = 0; n < 10; ++n)
    material->advance(*s, L, 0.05, false);
  const double h = 1e-6;
  const Tangent C = material->step(*s, 0.7 * L.transpose(), 0.05, false).tangent;
  double worst = 0.0;
  for (int k = 0; k < 9; ++k) {
    Mat3 Lp = 0.7 * L.transpose(), Lm = Lp;
    Lp(k / 3, k % 3) += h;
    Lm(k / 3, k % 3) -= h;
    const Mat3 fd =
        (material->step(*s, Lp, 0.05, false).stress - material->step(*s, Lm, 0.05, false).stress) /
        (2 * h);
    for (int i = 0; i < 9; ++i)
      worst = std::max(worst, std::abs(fd(i / 3, i % 3) - C(i, k)));
  }
  EXPECT_LT(worst, 1e-7 * C.norm());
  // The committed stress includes the dashpot: 2 eta D of the last step.
  const Mat3 D = 0.5 * (L + L.transpose());
  auto plain = std::make_shared<JaumannMaxwell>(m)->create_state();
  for (int n = 0; n < 10; ++n)
    JaumannMaxwell(m).advance(*plain, L, 0.05, false);
  EXPECT_LT((s->stress() - plain->stress() - 2 * eta * D).norm(), 1e-14);

  CellParameters p;
  p.height = 0.25;
  p.radial_cells = 16;
  p.axial_cells = 1;
  p.bottom = BottomWall::free_slip;
  p.time_step = 0.02;
  const double omega = 1e-4; // Wi ~ 3e-4
  p.drive = Schedule::parse("steady(rate=1e-4, duration=1)", DrivenQuantity::angular_velocity);
  CouetteCell cell(MPI_COMM_WORLD, p, material);
  const double K = 4 * units::pi * p.height / (1.0 - 0.25);
  double err = 0.0;
  while (!cell.finished()) {
    const StepReport& r = cell.step();
    const double exact = K * omega * (G * tau * (1 - std::exp(-r.time / tau)) + eta);
    err = std::max(err, std::abs(r.torque_reaction / exact - 1));
  }
  if (root())
    std::cout << "Maxwell + dashpot: max |T / T_exact - 1| " << err << "\n";
  EXPECT_LT(err, 1e-4); // space error and O(Wi^2), as the linear torque law test
}

TEST(ViscousMaterial, PlateauLawWithDashpotResolvesAConvergedBand) {
  // The plateau law with the dashpot is Bingham's fluid, whose steady planar Couette band has a
  // closed form (tests/fem/bingham_band.hpp), on which the plain plateau law stops
  // (RobustSolveUpToTheOnsetOfLocalization). The cell runs through the onset and its band width
  // converges to the closed form under refinement of the wall cells.
  const test::BinghamBand band = test::bingham_band();
  const double x = band.x, A = band.A, exact = band.width;
  const auto material = band.material;
  std::vector<double> widths;
  for (unsigned refinements : {0u, 1u, 2u}) {
    CellParameters p;
    p.height = 0.25;
    p.radial_cells = 16;
    p.axial_cells = 1;
    p.radial_grading = 2.0;
    p.inner_wall_refinements = refinements;
    p.bottom = BottomWall::free_slip;
    p.time_step = 0.05;
    p.min_time_step = p.time_step / 1024;
    p.drive = Schedule::parse("steady(rate=0.5, duration=6)", DrivenQuantity::angular_velocity);
    CouetteCell cell(MPI_COMM_WORLD, p, material);
    while (!cell.finished())
      ASSERT_NO_THROW(cell.step()) << "t = " << cell.time() << ", refinements " << refinements;
    widths.push_back(shear_band_width(cell.radial_profile(0.5 * p.height, 400), 0.1, p.inner_radius,
                                      p.outer_radius));
    if (root())
      std::cout << "plateau law + dashpot, wall refinements " << refinements << ": band width "
                << widths.back() << " (closed form " << exact << ", r_c - R_i " << x - 1
                << "), torque " << cell.last().torque_reaction << " (closed form "
                << 2 * units::pi * p.height * A << ")\n";
  }
  EXPECT_NEAR(widths.back(), exact, 0.02 * exact);
  EXPECT_LT(std::abs(widths[2] - widths[1]), 1e-3 * exact); // converged in h (4e-5 measured)
}

TEST(CouetteProgram, BadUnitsOrViscosityStopBeforeAnyWork) {
  const ScratchDir d("enduring_fem_test_");
  const std::string out = (d / "out.h5").string();
  const std::string law = write(d / "law.prm", law::to_prm(law::Parameters::example()));
  for (const auto& [text, key] :
       {std::pair<std::string, std::string>{"subsection Units\n set Law = imperial\nend\n", "Law"},
        {"subsection Regularization\n set Viscosity = -1\nend\n", "Viscosity"}}) {
    // One file per case: a rank still reading the last one must not see it rewritten.
    const std::string cell = write(d / (key + ".prm"), cell_prm(nullptr) + text);
    try {
      couette_main({cell, "--law", law, "-o", out});
      ADD_FAILURE() << "no InputError for " << key;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << e.what();
      EXPECT_EQ(std::string(e.what()).find('\n'), std::string::npos) << e.what();
    }
  }
  EXPECT_FALSE(std::filesystem::exists(out));
  EXPECT_FALSE(std::filesystem::exists(out + ".part"));
}
