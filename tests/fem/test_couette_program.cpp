// The Couette cell with the age-spectrum law of coupling/ (fem/age_spectrum_material.hpp) and
// the `enduring couette` program (fem/couette_main.hpp): the adapter's tangent, the law's
// single-cohort option against the built-in Jaumann-Maxwell material in the cell, the
// calibrated example law in the cell, and the command line (bad input stops before any work
// with InputError and leaves no output; a run writes HDF5, CSV and the PVD record).
#include "fem/age_spectrum_material.hpp"
#include "fem/couette_cell.hpp"
#include "fem/couette_main.hpp"
#include "fem/maxwell.hpp"
#include "tests/fem/mpi_scratch.hpp"

#include "common/error.hpp"
#include "common/hdf5.hpp"
#include "coupling/law_prm.hpp"
#include "coupling/point.hpp"
#include "tests/coupling/law_fixtures.hpp"

#include <deal.II/base/mpi.h>

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <unistd.h>

using namespace enduring;
using namespace enduring::fem;
namespace fs = std::filesystem;
using enduring::fem::test::root;
using enduring::fem::test::ScratchDir;

namespace {

// The law's single-cohort option: one age bin [0, inf), constant population rate 0 and stress
// rate 1/tau, isotropic stiffness 2 G, no formation, no clamp; every point starts with one
// cohort of unit population and no stress. Then sigma° = 2 G D - sigma/tau.
std::shared_ptr<const Material> single_cohort_law(double G, double tau) {
  law::Parameters p;
  p.partition = AgePartition(std::vector<double>{});
  p.long_bins = 0;
  p.population_rate = {0.0};
  p.stress_rate = {1.0 / tau};
  p.stiffness_scale = {G};
  p.fabric = {law::Fabric{}};
  p.tension_clamp = false;
  const law::Law law(p);
  law::State s = law.initial_state();
  s.flow_frame = AgeSpectrumMaterial::couette_flow_frame();
  law.add_cohort(s, 1.0, 0.0, Mat3::Zero());
  return std::make_shared<AgeSpectrumMaterial>(p, s);
}

std::shared_ptr<const Material> maxwell(double G, double tau) {
  MaxwellParameters m;
  m.shear_modulus = G;
  m.relaxation_time = tau;
  return std::make_shared<JaumannMaxwell>(m);
}

CellParameters planar_annulus(const std::string& schedule, double dt) {
  CellParameters p;
  p.height = 0.25;
  p.radial_cells = 16;
  p.axial_cells = 1;
  p.bottom = BottomWall::free_slip;
  p.time_step = dt;
  p.drive = Schedule::parse(schedule, DrivenQuantity::angular_velocity);
  return p;
}

std::vector<StepReport> run(CouetteCell& cell) {
  std::vector<StepReport> out;
  while (!cell.finished())
    out.push_back(cell.step());
  return out;
}

// A stressed state in the Couette basis under a general velocity gradient.
Mat3 general_gradient() {
  Mat3 L;
  L << 0.05, 0.2, -0.1, 0.6, -0.1, 0.3, 0.1, -0.2, 0.05;
  return L;
}

} // namespace

TEST(AgeSpectrumAdapter, TangentMatchesFiniteDifferences) {
  for (const auto& material :
       {single_cohort_law(1.0, 1.0),
        std::shared_ptr<const Material>(
            std::make_shared<AgeSpectrumMaterial>(law::Parameters::example()))}) {
    auto s = material->create_state();
    for (int n = 0; n < 20; ++n) {
      material->step(*s, general_gradient(), 0.05, false);
      s->commit();
    }
    const Mat3 L = 0.7 * general_gradient().transpose();
    const double dt = 0.05, h = 1e-6;
    const Tangent C = material->step(*s, L, dt, false).tangent;
    double worst = 0.0;
    for (int k = 0; k < 9; ++k) {
      Mat3 Lp = L, Lm = L;
      Lp(k / 3, k % 3) += h;
      Lm(k / 3, k % 3) -= h;
      const Mat3 fd =
          (material->step(*s, Lp, dt, false).stress - material->step(*s, Lm, dt, false).stress) /
          (2 * h);
      for (int i = 0; i < 9; ++i)
        worst = std::max(worst, std::abs(fd(i / 3, i % 3) - C(i, k)));
    }
    if (root())
      std::cout << material->describe() << ": tangent error " << worst / C.norm() << "\n";
    EXPECT_LT(worst, 1e-5 * C.norm());
    // The cell asks only for the columns of L_theta_r and L_theta_z (one spin direction fewer
    // for the adapter): the same stress and the same numbers in those columns.
    const TangentColumns couette = (1u << 3) | (1u << 5);
    const MaterialResponse full = material->step(*s, L, dt, false);
    const MaterialResponse part = material->step(*s, L, dt, false, couette);
    EXPECT_EQ((part.stress - full.stress).norm(), 0.0);
    for (int k : {3, 5})
      EXPECT_EQ((part.tangent.col(k) - full.tangent.col(k)).norm(), 0.0) << "column " << k;
  }
}

TEST(AgeSpectrumAdapter, ReproducesTheMaterialPointDriver) {
  // The law-in-the-cell check at one point: the adapter driven in the Couette basis with the
  // simple shear of a thin gap, L_theta_r = gamma, reproduces `enduring point`
  // (law::run_point, v_x = gamma z) for steady -> stop and oscillatory schedules, with the
  // anisotropic full law (fabric per bin, formation with onset stress, clamp): the flow-frame
  // mapping x -> e_theta, y -> e_z, z -> e_r is right. Same steps as run_point: each segment
  // cut into equal steps of at most dt, each with the exact mean rate.
  const Mat3 P = AgeSpectrumMaterial::couette_flow_frame();
  const law::Parameters params = law::testing::full_law();
  const AgeSpectrumMaterial material(params);
  for (const char* text : {"steady(rate=0.1, duration=3); stop(duration=2)",
                           "oscillate(amplitude=0.05, period=2, cycles=2); stop(duration=1)"}) {
    const Schedule schedule = Schedule::parse(text);
    const double dt = 0.01;
    const auto reference = law::run_point(params, schedule, dt);
    auto state = material.create_state();
    double worst = 0.0, scale = 0.0;
    std::size_t n = 1;
    for (const Segment& segment : schedule.segments()) {
      const auto steps = static_cast<std::size_t>(std::ceil(segment.duration / dt - 1e-9));
      const double h = segment.duration / static_cast<double>(steps);
      for (std::size_t i = 0; i < steps; ++i, ++n) {
        Mat3 L = Mat3::Zero();
        L(1, 0) = (segment.integral(h * (i + 1)) - segment.integral(h * i)) / h;
        material.step(*state, L, h, false);
        state->commit();
        const Mat3 expected = P * reference.at(n).total() * P.transpose();
        worst = std::max(worst, (state->stress() - expected).norm());
        scale = std::max(scale, expected.norm());
      }
    }
    EXPECT_EQ(n, reference.size()) << text;
    if (root())
      std::cout << "law at a cell point vs enduring point (" << text
                << "): max |sigma - sigma_point| / max |sigma| " << worst / scale << "\n";
    EXPECT_LT(worst, 1e-8 * scale) << text;
  }
}

TEST(AgeSpectrumAdapter, SingleCohortLawMatchesBuiltInMaxwellInTheCell) {
  // Startup to Wi ~ 0.3 and stop: both materials integrate the same law (Strang splitting,
  // the law with the exponential rotation, the built-in one with the Cayley map), so the
  // torque histories agree to O(dt^2 Wi^3).
  const CellParameters p = planar_annulus("steady(rate=0.11, duration=4); stop(duration=1)", 0.02);
  CouetteCell with_law(MPI_COMM_WORLD, p, single_cohort_law(1.0, 1.0));
  CouetteCell built_in(MPI_COMM_WORLD, p, maxwell(1.0, 1.0));
  const auto a = run(with_law), b = run(built_in);
  double scale = 0.0, diff = 0.0;
  unsigned newton = 0;
  for (std::size_t n = 0; n < a.size(); ++n) {
    scale = std::max(scale, std::abs(b[n].torque_reaction));
    diff = std::max(diff, std::abs(a[n].torque_reaction - b[n].torque_reaction));
    newton = std::max(newton, a[n].newton_iterations);
  }
  if (root())
    std::cout << "single-cohort law vs built-in Maxwell: max torque difference / max torque "
              << diff / scale << ", Newton iterations <= " << newton << "\n";
  EXPECT_LT(diff, 1e-5 * scale);
  EXPECT_LE(newton, 5u);
}

TEST(AgeSpectrumAdapter, ExampleLawRunsInTheCell) {
  // The documented law.prm example (short-age table, Eq. 23 long ages, formation): shear,
  // then stop. Long-age contacts hardly relax after the stop (tau = c_s / gamma_eq -> inf),
  // so most of the torque stays (paper Sec. IV, Figs. 8-9).
  CellParameters p = planar_annulus("steady(rate=0.1, duration=3); stop(duration=1)", 0.02);
  p.radial_cells = 6;
  p.axial_cells = 2;
  p.bottom = BottomWall::no_slip;
  CouetteCell cell(MPI_COMM_WORLD, p,
                   std::make_shared<AgeSpectrumMaterial>(law::Parameters::example()));
  const auto h = run(cell);
  double T_s = 0.0;
  unsigned newton = 0;
  for (const auto& s : h) {
    if (std::abs(s.time - 3.0) < 1e-9)
      T_s = s.torque_reaction;
    newton = std::max(newton, s.newton_iterations);
  }
  const double kept = h.back().torque_reaction / T_s;
  if (root())
    std::cout << "example law: torque at stop " << T_s << ", kept after 1 time unit " << kept
              << ", Newton iterations <= " << newton << "\n";
  EXPECT_GT(T_s, 0.0);
  EXPECT_GT(kept, 0.5);
  EXPECT_LT(kept, 1.0);
}

namespace {

std::string write(const fs::path& file, const std::string& text) {
  if (root())
    std::ofstream(file) << text;
  MPI_Barrier(MPI_COMM_WORLD);
  return file.string();
}

const char* const small_cell = R"(subsection Geometry
  set Height = 0.25
end
subsection Mesh
  set Radial cells = 8
  set Axial cells = 1
end
subsection Boundary
  set Bottom = free-slip
end
subsection Schedule
  set Segments = steady(rate=1e-3, duration=1); stop(duration=0.5)
end
subsection Time
  set Time step = 0.05
end
subsection Output
  set Profile times = 0.5, 1.5
  set Field interval = 10
end
)";

} // namespace

TEST(CouetteProgram, BadInputStopsBeforeAnyWork) {
  const ScratchDir d("enduring_fem_test_");
  const std::string good = write(d / "cell.prm", small_cell);
  const std::string out = (d / "out.h5").string();
  const auto fails = [&](const std::vector<std::string>& args, const std::string& key) {
    try {
      couette_main(args);
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << e.what();
      EXPECT_EQ(std::string(e.what()).find('\n'), std::string::npos) << e.what();
      return;
    }
    ADD_FAILURE() << "no InputError for " << key;
  };
  fails({}, "CELL.prm missing");
  fails({good}, "exactly one of --law");
  fails({good, "--material", "hooke"}, "--material");
  fails({good, "--material", "maxwell", "--frobnicate"}, "--frobnicate");
  fails({(d / "missing.prm").string(), "--material", "maxwell"}, "missing.prm");
  fails({write(d / "a.prm", "subsection Geometry\n set Outer radius = 0.5\nend\n"), "--material",
         "maxwell", "-o", out},
        "Geometry/Outer radius");
  fails({write(d / "b.prm", "subsection Mesh\n set Degree = 9\nend\n"), "--material", "maxwell",
         "-o", out},
        "Mesh/Degree");
  fails({write(d / "c.prm", "subsection Schedule\n set Driven quantity = shear rate\nend\n"),
         "--material", "maxwell", "-o", out},
        "Schedule/Driven quantity");
  fails({write(d / "e.prm", "subsection Schedule\n set Driven quantity = torque\nend\n"
                            "subsection Boundary\n set Outer wall = co-rotating\nend\n"),
         "--material", "maxwell", "-o", out},
        "Boundary/Outer wall");
  fails({write(d / "f.prm", "subsection Maxwell material\n set Relaxation time = 0\nend\n"),
         "--material", "maxwell", "-o", out},
        "Maxwell material/Relaxation time");
  fails(
      {good, "--law", write(d / "law.prm", "subsection Breakage\n set c_s = -1\nend\n"), "-o", out},
      "c_s");
  EXPECT_FALSE(fs::exists(out));
  EXPECT_FALSE(fs::exists(out + ".part"));
}

TEST(CouetteProgram, SIInputGivesTheSameRunInSIUnits) {
  // The small cell in SI (R = 50 um, rho_s = 2650 kg/m^3, time unit 2 ms): lengths, times,
  // rates and the modulus converted; the torque comes back converted.
  const ScratchDir d("enduring_fem_test_");
  const units::SIScale si;
  using units::Quantity;
  const auto v = [&](Quantity q, double x) {
    std::ostringstream o;
    o.precision(17);
    o << si.to_si(q, x);
    return o.str();
  };
  std::ostringstream cell;
  cell << small_cell << "subsection Units\n set System = SI\nend\n"
       << "subsection Geometry\n set Inner radius = " << v(Quantity::length, 1)
       << "\n set Outer radius = " << v(Quantity::length, 2)
       << "\n set Height = " << v(Quantity::length, 0.25) << "\nend\n"
       << "subsection Schedule\n set Units = SI\n set Segments = steady(rate="
       << v(Quantity::rate, 1e-3) << ", duration=" << v(Quantity::time, 1)
       << "); stop(duration=" << v(Quantity::time, 0.5) << ")\nend\n"
       << "subsection Time\n set Time step = " << v(Quantity::time, 0.05) << "\nend\n"
       << "subsection Maxwell material\n set Shear modulus = " << v(Quantity::stress, 1)
       << "\n set Relaxation time = " << v(Quantity::time, 1) << "\nend\n"
       << "subsection Output\n set Profile times = " << v(Quantity::time, 0.5)
       << "\n set Field interval = 0\nend\n";
  const std::string out = (d / "si.h5").string();
  EXPECT_EQ(couette_main({write(d / "si.prm", cell.str()), "--material", "maxwell", "-o", out}), 0);
  MPI_Barrier(MPI_COMM_WORLD);
  if (!root())
    return;
  const h5::File f = h5::File::open_read(out);
  const auto torque = f.read<double>("torque/reaction");
  const double K = 4 * units::pi * 0.25 / (1.0 - 0.25);
  ASSERT_EQ(torque.size(), 30u);
  EXPECT_NEAR(si.from_si(Quantity::torque, torque[19]) / (K * 1e-3 * (1 - std::exp(-1.0))), 1.0,
              1e-4);
  EXPECT_EQ(f.attr_string("units"), "SI");
}

TEST(CouetteProgram, RunsWithALawFile) {
  // --law LAW.prm: the documented example law written by coupling/ and read back.
  const ScratchDir d("enduring_fem_test_");
  const std::string law_file = write(d / "law.prm", law::to_prm(law::Parameters::example()));
  const std::string cell =
      write(d / "cell.prm", std::string(small_cell) + "subsection Schedule\n set Segments = "
                                                      "steady(rate=0.1, duration=0.2)\nend\n"
                                                      "subsection Output\n set Profile times = "
                                                      "0.1\n set Field interval = 0\nend\n");
  const std::string out = (d / "law_run.h5").string();
  EXPECT_EQ(couette_main({cell, "--law", law_file, "-o", out}), 0);
  MPI_Barrier(MPI_COMM_WORLD);
  if (!root())
    return;
  const h5::File f = h5::File::open_read(out);
  EXPECT_EQ(f.read<double>("torque/time").size(), 4u);
  EXPECT_GT(f.read<double>("torque/reaction").back(), 0.0);
  EXPECT_EQ(law::read_file(law_file), law::Parameters::example());
  EXPECT_NE(f.attr_string("law").find("Breakage"), std::string::npos);
}

TEST(CouetteProgram, PrintsDocumentedDefaults) {
  testing::internal::CaptureStdout();
  EXPECT_EQ(couette_main({"--print-parameters"}), 0);
  const std::string text = testing::internal::GetCapturedStdout();
  if (root()) {
    EXPECT_NE(text.find("Inner wall refinements"), std::string::npos);
    EXPECT_NE(text.find("Driven quantity"), std::string::npos);
  }
}

TEST(CouetteProgram, WritesTorqueProfilesAndFields) {
  const ScratchDir d("enduring_fem_test_");
  const std::string out = (d / "run.h5").string();
  EXPECT_EQ(couette_main({write(d / "cell.prm", small_cell), "--material", "maxwell", "-o", out}),
            0);
  MPI_Barrier(MPI_COMM_WORLD);
  if (!root())
    return;
  ASSERT_TRUE(fs::exists(out));
  EXPECT_FALSE(fs::exists(out + ".part"));
  const h5::File f = h5::File::open_read(out);
  const auto time = f.read<double>("torque/time");
  const auto torque = f.read<double>("torque/reaction");
  ASSERT_EQ(time.size(), 30u);
  EXPECT_NEAR(time.back(), 1.5, 1e-12);
  // Linear torque law at t = 1 (the stop): K G tau Omega (1 - e^{-1}).
  const double K = 4 * units::pi * 0.25 / (1.0 - 0.25);
  EXPECT_NEAR(torque[19] / (K * 1e-3 * (1 - std::exp(-1.0))), 1.0, 1e-4);
  h5::Shape shape;
  f.read<double>("profiles/velocity", &shape);
  EXPECT_EQ(shape, (h5::Shape{2, 50}));
  EXPECT_EQ(f.read<double>("profiles/band_width").size(), 2u);
  EXPECT_NE(f.attr_string("parameters").find("Profile times"), std::string::npos);
  EXPECT_TRUE(fs::exists(d / "run_torque.csv"));
  EXPECT_TRUE(fs::exists(d / "run_profiles.csv"));
  EXPECT_TRUE(fs::exists(d / "run_fields" / "fields.pvd"));
  EXPECT_TRUE(fs::exists(d / "run_fields" / "fields_0003.pvtu"));
}
