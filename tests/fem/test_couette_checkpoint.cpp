// The Couette cell with prescribed kinematics against the material-point driver, and
// checkpoint/restart of the cell and of the `enduring couette` program.
//
// Law in the cell: the velocity u_theta = d(t) r ln(r / R_o) has r d(u/r)/dr = d(t) at every
// radius, so in the co-rotating local basis (fem/README.md) every quadrature point sees the
// homogeneous simple shear L_theta_r = d: exactly what `enduring point` (law::run_point, v_x =
// gamma z) drives, with the flow frame x -> e_theta, y -> e_z, z -> e_r. The field and its
// derivatives are imposed analytically (CouetteCell::step_prescribed, no momentum solve), so
// the comparison is exact up to round-off: the u/r term cancels to ~1e-17 relative, far below
// the 1e-8 asked. A cell that forgot the u/r term would see d (1 + ln(r/R_o)), which varies
// over the gap and fails. Rigid rotation u = Omega(t) r after a shear gives L_eff = 0: the
// point driver's rest (stop) from the same stressed state, so the stress turns with the
// material and no new stress appears.
//
// Restart: an interrupted and restarted run continues from bit-identical states (mesh,
// velocity and law state as exact doubles, the same partition), so on the same number of ranks
// the torque history is identical; restarting a 2-rank checkpoint on one rank repartitions and
// agrees to solver tolerance.
#include "fem/age_spectrum_material.hpp"
#include "fem/couette_cell.hpp"
#include "fem/couette_main.hpp"
#include "tests/fem/mpi_scratch.hpp"

#include "common/error.hpp"
#include "common/hdf5.hpp"
#include "coupling/law_prm.hpp"
#include "coupling/point.hpp"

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

// A thin gap, 4 x 2 cells of Q2: 72 quadrature points and 6 wall probes.
CellParameters thin_gap(const std::string& schedule, double dt) {
  CellParameters p;
  p.inner_radius = 1.0;
  p.outer_radius = 1.05;
  p.height = 0.1;
  p.radial_cells = 4;
  p.axial_cells = 2;
  p.degree = 2;
  p.time_step = dt;
  p.drive = Schedule::parse(schedule, DrivenQuantity::angular_velocity);
  return p;
}

// Every quadrature point of a prescribed-kinematics cell against law::run_point under
// `point_schedule`; `field` gives the cell's velocity. Returns max |sigma - sigma_point| /
// max |sigma_point| over all points and steps (all ranks).
double worst_point_difference(const law::Parameters& law_parameters, const CellParameters& p,
                              const VelocityField& field, const std::string& point_schedule,
                              std::size_t* compared = nullptr) {
  const auto reference =
      law::run_point(law_parameters, Schedule::parse(point_schedule), p.time_step);
  CouetteCell cell(MPI_COMM_WORLD, p, std::make_shared<AgeSpectrumMaterial>(law_parameters));
  const Mat3 P = AgeSpectrumMaterial::couette_flow_frame();
  double worst = 0.0, scale = 0.0;
  std::size_t n = 0, points = 0;
  while (!cell.finished()) {
    cell.step_prescribed(field);
    ++n;
    EXPECT_LT(n, reference.size());
    if (n >= reference.size())
      break;
    EXPECT_NEAR(reference[n].time, cell.time(), 1e-12);
    const Mat3 expected = P * reference[n].total() * P.transpose();
    scale = std::max(scale, expected.norm());
    cell.for_each_local_stress([&](double, double, const Mat3& s) {
      worst = std::max(worst, (s - expected).norm());
      ++points;
    });
  }
  EXPECT_EQ(n + 1, reference.size());
  if (compared)
    *compared = dealii::Utilities::MPI::sum(points, MPI_COMM_WORLD);
  return dealii::Utilities::MPI::max(worst, MPI_COMM_WORLD) / scale;
}

// Mean over [t0, t1] of the cell's drive.
double mean_drive(const CellParameters& p, double t0, double t1) {
  return (p.drive.integral(t1) - p.drive.integral(t0)) / (t1 - t0);
}

} // namespace

TEST(CouetteLawInTheCell, EveryPointReproducesThePointDriver) {
  // The documented example law (law.prm defaults: short-age table, Eq. 23 long ages,
  // formation): steady -> stop and oscillation -> stop, dt = 0.01 as the point driver.
  const law::Parameters law_parameters = law::Parameters::example();
  for (const char* text : {"steady(rate=0.1, duration=3); stop(duration=2)",
                           "oscillate(amplitude=0.05, period=2, cycles=2); stop(duration=1)"}) {
    const CellParameters p = thin_gap(text, 0.01);
    const VelocityField shear = [&](double r, double, double t0, double t1) {
      const double d = mean_drive(p, t0, t1), l = std::log(r / p.outer_radius);
      return PrescribedVelocity{d * r * l, d * (l + 1.0), 0.0};
    };
    std::size_t compared = 0;
    const double worst = worst_point_difference(law_parameters, p, shear, text, &compared);
    if (root())
      std::cout << "law in the cell vs enduring point (" << text << "): " << compared
                << " point-steps, max |sigma - sigma_point| / max |sigma| " << worst << "\n";
    EXPECT_GT(compared, 70u * 500u);
    EXPECT_LT(worst, 1e-8) << text;
  }
}

TEST(CouetteLawInTheCell, RigidRotationFromAStressedStateAddsNoStress) {
  // Shear for 3 time units, then the material turns rigidly, u = Omega(t) r with an
  // oscillating Omega of amplitude 0.5 (both cylinders together): L_eff = 0, so every point
  // must follow the point driver at rest (stop) from the same stressed state: the stress
  // components in the co-rotating basis only relax as the law says, no stress from the spin.
  const law::Parameters law_parameters = law::Parameters::example();
  const CellParameters p =
      thin_gap("steady(rate=0.1, duration=3); oscillate(amplitude=0.5, period=1, cycles=2)", 0.01);
  const VelocityField field = [&](double r, double, double t0, double t1) {
    const double d = mean_drive(p, t0, t1);
    if (t1 <= 3.0 + 1e-12) {
      const double l = std::log(r / p.outer_radius);
      return PrescribedVelocity{d * r * l, d * (l + 1.0), 0.0};
    }
    return PrescribedVelocity{d * r, d, 0.0};
  };
  const double worst = worst_point_difference(law_parameters, p, field,
                                              "steady(rate=0.1, duration=3); stop(duration=2)");
  if (root())
    std::cout << "rigid rotation after shear vs the point at rest: max |sigma - sigma_point| / "
                 "max |sigma| "
              << worst << "\n";
  EXPECT_LT(worst, 1e-8);
}

TEST(CouetteRestart, SavedCellContinuesIdentically) {
  // The example law (variable-size state), a no-slip bottom, inertia, a refined inner wall
  // (hanging nodes), contact dashpots: run 6 steps, save, run to the end; a cell restored from the
  // files must give the same torque history as the one that went on (bit-identical on the same
  // ranks). A one-rank cell restored from the same files (a 2-rank checkpoint repartitioned when
  // run on 2 ranks) agrees to solver tolerance.
  CellParameters p;
  p.radial_cells = 4;
  p.axial_cells = 2;
  p.radial_grading = 2.0;
  p.inner_wall_refinements = 1;
  p.density = 0.5;
  p.time_step = 0.05;
  p.drive = Schedule::parse("steady(rate=0.1, duration=0.4); stop(duration=0.2)",
                            DrivenQuantity::angular_velocity);
  // With contact dashpots (docs/theory.md 3.3a): the checkpoint must carry the last step's
  // viscous stress too, the part of the committed stress that is not history.
  law::Parameters law_parameters = law::Parameters::example();
  law_parameters.viscosity = 0.5;
  const auto material = std::make_shared<AgeSpectrumMaterial>(law_parameters);
  const ScratchDir dir("enduring_fem_restart_");
  const std::string prefix = (dir / "cell").string();

  CouetteCell cell(MPI_COMM_WORLD, p, material);
  for (int n = 0; n < 6; ++n)
    cell.step();
  const CellCheckpoint k = cell.save(prefix);
  std::vector<StepReport> went_on;
  while (!cell.finished())
    went_on.push_back(cell.step());

  CouetteCell restored(MPI_COMM_WORLD, p, material, prefix, k);
  EXPECT_EQ(restored.steps_taken(), 6u);
  EXPECT_EQ(restored.n_dofs(), cell.n_dofs());
  std::vector<StepReport> again;
  while (!restored.finished())
    again.push_back(restored.step());
  ASSERT_EQ(again.size(), went_on.size());
  double same = 0.0, scale = 0.0;
  for (std::size_t n = 0; n < again.size(); ++n) {
    scale = std::max(scale, std::abs(went_on[n].torque_reaction));
    same = std::max({same, std::abs(again[n].torque_reaction - went_on[n].torque_reaction),
                     std::abs(again[n].torque_wall - went_on[n].torque_wall),
                     std::abs(again[n].angle - went_on[n].angle)});
  }
  EXPECT_GT(scale, 0.0);
  EXPECT_EQ(same, 0.0) << "restart on the same ranks is bit-identical";

  double other = 0.0;
  if (root()) {
    CouetteCell one_rank(MPI_COMM_SELF, p, material, prefix, k);
    std::size_t n = 0;
    while (!one_rank.finished() && n < went_on.size()) {
      const StepReport& s = one_rank.step();
      other = std::max({other, std::abs(s.torque_reaction - went_on[n].torque_reaction),
                        std::abs(s.torque_wall - went_on[n].torque_wall)});
      ++n;
    }
    EXPECT_EQ(n, went_on.size());
    EXPECT_TRUE(one_rank.finished());
    std::cout << "restart: same ranks difference " << same << ", on one rank " << other / scale
              << " of the torque scale " << scale << "\n";
    EXPECT_LT(other, 1e-9 * scale);
  }
}

namespace {

std::string read_text(const fs::path& f) {
  std::ifstream in(f);
  std::ostringstream o;
  o << in.rdbuf();
  return o.str();
}

} // namespace

TEST(CouetteRestart, InterruptedProgramGivesTheSameOutputs) {
  // `enduring couette --law LAW.prm` stopped after 7 of 20 steps (as by SIGTERM: exit 143,
  // checkpoint written), refused without --restart, then continued with --restart: the
  // torque history, the profiles (one before, one after the stop), the CSV files and the .pvd
  // record equal those of an uninterrupted run, and the checkpoint files are gone.
  const ScratchDir d("enduring_fem_ckpt_");
  const std::string law_file = (d / "law.prm").string();
  if (root()) {
    std::ofstream(law_file) << law::to_prm(law::Parameters::example());
    std::ofstream(d / "cell.prm") << R"(subsection Geometry
  set Height = 0.25
end
subsection Mesh
  set Radial cells = 6
  set Axial cells = 1
end
subsection Boundary
  set Bottom = free-slip
end
subsection Schedule
  set Segments = steady(rate=0.1, duration=0.6); stop(duration=0.4)
end
subsection Time
  set Time step = 0.05
end
subsection Output
  set Profile times = 0.2, 0.8
  set Profile points = 8
  set Field interval = 5
  set Checkpoint interval = 0
end
)";
  }
  MPI_Barrier(MPI_COMM_WORLD);
  const std::string cell = (d / "cell.prm").string();
  const std::string full = (d / "full.h5").string(), cut = (d / "cut.h5").string();
  EXPECT_EQ(couette_main({cell, "--law", law_file, "-o", full}), 0);
  EXPECT_EQ(couette_main({cell, "--law", law_file, "-o", cut, "--stop-after-steps", "7"}),
            128 + SIGTERM);
  MPI_Barrier(MPI_COMM_WORLD);
  EXPECT_TRUE(fs::exists(cut + ".ckpt"));
  EXPECT_TRUE(fs::exists(cut + ".part"));
  EXPECT_FALSE(fs::exists(cut));
  try {
    couette_main({cell, "--law", law_file, "-o", cut});
    ADD_FAILURE() << "a leftover checkpoint was not refused";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("--restart"), std::string::npos) << e.what();
  }
  try { // another law is refused
    couette_main({cell, "--material", "maxwell", "-o", cut, "--restart"});
    ADD_FAILURE() << "a checkpoint of another material was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("other parameters"), std::string::npos) << e.what();
  }
  EXPECT_EQ(couette_main({cell, "--law", law_file, "-o", cut, "--restart"}), 0);
  MPI_Barrier(MPI_COMM_WORLD);
  if (!root())
    return;
  EXPECT_FALSE(fs::exists(cut + ".ckpt"));
  for (const auto& e : fs::directory_iterator(d))
    EXPECT_EQ(e.path().string().find(".ckpt"), std::string::npos) << e.path();
  const h5::File a = h5::File::open_read(full), b = h5::File::open_read(cut);
  for (const char* name :
       {"torque/time", "torque/wall", "torque/reaction", "torque/angle", "torque/newton_iterations",
        "profiles/time", "profiles/velocity", "profiles/stress_rtheta", "profiles/band_width"}) {
    const auto x = a.read<double>(name), y = b.read<double>(name);
    ASSERT_EQ(x.size(), y.size()) << name;
    for (std::size_t i = 0; i < x.size(); ++i)
      EXPECT_EQ(x[i], y[i]) << name << "[" << i << "]";
  }
  EXPECT_EQ(a.read<double>("torque/time").size(), 20u);
  EXPECT_EQ(a.read<double>("profiles/time").size(), 2u);
  EXPECT_EQ(read_text(d / "full_torque.csv"), read_text(d / "cut_torque.csv"));
  EXPECT_EQ(read_text(d / "full_profiles.csv"), read_text(d / "cut_profiles.csv"));
  // The .pvd record without deal.II's "generated on DATE at TIME" header.
  const auto record = [&](const char* run) {
    const std::string text = read_text(d / (std::string(run) + "_fields") / "fields.pvd");
    return text.substr(std::min(text.size(), text.find("<VTKFile")));
  };
  EXPECT_EQ(record("full"), record("cut"));
  EXPECT_NE(record("cut").find("fields_0004.pvtu"), std::string::npos);
  EXPECT_TRUE(fs::exists(d / "cut_fields" / "fields_0004.pvtu"));
}
