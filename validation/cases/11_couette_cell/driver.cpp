// Case 11: the Couette cell (fem/) with the calibrated law (README.md): torque relaxation after
// the inner cylinder stops, torque-angle loops under oscillation, the shear band at three
// refinements.
#include "validation/cases/branches.hpp"
#include "validation/cases/calibration.hpp"
#include "validation/cases/drivers.hpp"
#include "validation/cases/preshear.hpp"
#include "validation/cases/support.hpp"

#include "common/hdf5.hpp"
#include "dem/run/ensemble.hpp"

#include <Eigen/Dense>

#include <algorithm>
#include <array>
#include <cmath>
#include <fstream>
#include <future>
#include <limits>
#include <sstream>

namespace enduring::validation {

namespace {

constexpr double pi = 3.14159265358979323846;

// The cell: a planar annulus (free-slip bottom, free top: z-invariant) of R_i = 20, R_o = 40
// particle radii, p = 2, 8 coarse radial cells graded toward the inner wall, each split into
// `subdivisions` equal radial cells (the refinement study: doubling it halves h everywhere,
// at the band edge too), the wall cells refined twice more; the inner cylinder turns at
// Omega = 0.05 (wall shear rate ~0.1 for a uniform stress, more where the flow localizes).
constexpr double omega = 0.05, t_steady = 20.0;
// The material's mass density in code units (particle mass 1, radius 1): the DEM's volume
// fraction 0.6 (validation/cases/shared/preshear_*.prm) times the solid density 3 / (4 pi).
// The cell is dynamic (rho du/dt in the momentum balance): the calibrated law's steady flow
// curve decreases with the rate below gamma_dot ~ 0.02 (its minimum), the quasi-static
// incremental problem then loses ellipticity where the rate is low (the outer wall, t ~ 13) and
// fails; inertia keeps each step's Jacobian positive (fem/README.md, "Localization").
constexpr double density = 0.6 * 3.0 / (4.0 * pi);

std::string cell_prm(int subdivisions, const std::string& segments, double dt,
                     const std::string& profile_times) {
  std::ostringstream o;
  o << "subsection Geometry\n  set Inner radius = 20\n  set Outer radius = 40\n  set Height = 2\n"
    << "end\nsubsection Mesh\n  set Radial cells = 8\n  set Axial cells = 1\n"
    << "  set Radial grading = 3\n  set Radial subdivisions = " << subdivisions
    << "\n  set Inner wall refinements = 2\n  set Degree = 2\nend\n"
    << "subsection Boundary\n  set Bottom = free-slip\nend\n"
    // The start-up's wall layer: at most 0.05 of strain per sub-step (fem/README.md, "Robust
    // solve"; the paper tier's finest mesh needs it).
    << "subsection Solver\n  set Maximum strain increment = 0.05\nend\n"
    << "subsection Schedule\n  set Segments = " << segments << "\nend\n"
    << "subsection Time\n  set Time step = " << dt << "\n  set Density = " << density << "\nend\n"
    << "subsection Output\n  set Profile times = " << profile_times
    << "\n  set Profile points = 2000\n  set Field interval = 0\n  set CSV = false\nend\n";
  return o.str();
}

struct Torque {
  std::vector<double> t, omega, angle, wall, reaction;
};

Torque read_torque(const std::string& file) {
  const h5::File f = h5::File::open_read(file);
  Torque q;
  q.t = f.read<double>("torque/time");
  q.omega = f.read<double>("torque/angular_velocity");
  q.angle = f.read<double>("torque/angle");
  q.wall = f.read<double>("torque/wall");
  q.reaction = f.read<double>("torque/reaction");
  return q;
}

std::vector<double> band_widths(const std::string& file) {
  return h5::File::open_read(file).read<double>("profiles/band_width");
}

} // namespace

CaseOutput run_couette_cell(const CaseContext& ctx) {
  CaseOutput o;
  // The law: calibrated as in case 09, with the slow relaxation rate of Eqs. 24-25 from case
  // 10's kicked stops: `enduring fit --perturbed` on their ensemble measures c_p from the breaks
  // by age (Eq. 24) and c_f = c_p - c_l from the branch-mean stress decay (Eq. 28); the mean
  // c_l over branches is reported for comparison.
  const Preshear pre = shared_preshear(ctx);
  const SlowRuns slow = slow_relaxation_runs(ctx, pre);
  const KickPlan kick = kick_plan(ctx.tier);
  std::vector<double> cl;
  for (int r = 0; r < pre.size(); ++r) { // one kicked branch per pre-shear state
    std::vector<double> t, sxz;
    for (const auto& q :
         read_stress_series(h5::File::open_read(dem::replica_file(slow.kicked.file, r))))
      if (q.time >= kick.t_b - 1e-9 && q.time <= kick.duration + 1e-9) {
        t.push_back(q.time);
        sxz.push_back(0.5 * (q.total()(0, 2) + q.total()(2, 0)));
      }
    cl.push_back(relaxation_fits(t, sxz, kick.t_b).c_l);
  }
  const Measurement c_l = replica_mean(cl);
  const std::string law = calibrated_law(ctx, {"--perturbed", slow.kicked.file});
  o.values["c_l_from_case_10"] = c_l;

  // Relaxation: steady, stop (0.5), then the perturbed rest, at three refinements.
  const bool quick = ctx.tier == Tier::quick;
  const double t_rest = quick ? 10.0 : 100.0, t_b = 0.5, dt = 0.02;
  std::ostringstream seg;
  seg << "steady(rate=" << omega << ", duration=" << t_steady << "); stop(duration=" << t_b
      << "); perturb(amplitude=" << kick.amplitude << ", kick_rate=" << kick.kick_rate
      << ", duration=" << t_rest - t_b << ")";
  std::ostringstream profiles;
  profiles << t_steady - dt << ", " << t_steady + t_rest;
  // Radial subdivisions of the three meshes: h halves from one to the next everywhere.
  const std::vector<int> levels = quick ? std::vector<int>{2, 4, 8} : std::vector<int>{4, 8, 16};
  auto run_level = [&](int level) {
    const std::string stem = "relax_s" + std::to_string(level);
    std::ofstream(ctx.work_dir / (stem + ".prm")) << cell_prm(level, seg.str(), dt, profiles.str());
    const std::string out = (ctx.work_dir / (stem + ".h5")).string();
    std::filesystem::remove(out);
    run_enduring({"couette", (ctx.work_dir / (stem + ".prm")).string(), "--law", law, "-o", out}, 1,
                 (ctx.work_dir / (stem + ".log")).string());
    return out;
  };
  // The oscillation: after the same steady shear, Omega = Omega_0 sin(2 pi t / T), T = 1, on
  // the middle mesh (the two coarse meshes run side by side first, the two cores' worth).
  const double period = 1.0;
  const int cycles = 4;
  std::ostringstream oseg;
  oseg << "steady(rate=" << omega << ", duration=" << t_steady << "); oscillate(amplitude=" << omega
       << ", period=" << period << ", cycles=" << cycles << ")";
  std::vector<std::string> files(levels.size());
  std::string osc_file;
  {
    auto a = std::async(std::launch::async, run_level, levels[0]);
    files[1] = run_level(levels[1]);
    files[0] = a.get();
    auto b = std::async(std::launch::async, [&] {
      std::ofstream(ctx.work_dir / "osc.prm")
          << cell_prm(levels[1], oseg.str(), period / 40, std::to_string(t_steady - dt));
      const std::string out = (ctx.work_dir / "osc.h5").string();
      std::filesystem::remove(out);
      run_enduring({"couette", (ctx.work_dir / "osc.prm").string(), "--law", law, "-o", out}, 1,
                   (ctx.work_dir / "osc.log").string());
      return out;
    });
    files[2] = run_level(levels[2]);
    osc_file = b.get();
  }

  // Shear band at the end of the steady shear on the three meshes (h, h/2, h/4 everywhere),
  // measured on the FE field (CouetteCell::shear_band_width). Richardson's estimate
  // (criteria.txt): the observed order q = log2(|w_h - w_h/2| / |w_h/2 - w_h/4|), the
  // extrapolated width w_h/4 + (w_h/4 - w_h/2) / (2^q - 1) and its distance from the finest
  // width (the finest mesh's discretization error). Converged: the two finest agree within 10%
  // and q > 0 (the changes shrink). Not finite if a change is exactly zero: then the
  // difference says nothing about the error.
  std::vector<double> w;
  for (std::size_t i = 0; i < levels.size(); ++i) {
    const double wi = band_widths(files[i]).at(0);
    w.push_back(wi);
    o.values["band_width_subdivisions_" + std::to_string(levels[i])] = {wi, 0};
  }
  const double d_coarse = std::abs(w[1] - w[0]), d_fine = std::abs(w[2] - w[1]);
  const double order = d_coarse > 0 && d_fine > 0 ? std::log2(d_coarse / d_fine)
                                                  : std::numeric_limits<double>::quiet_NaN();
  const double extrapolated = order > 0 ? w[2] + (w[2] - w[1]) / (std::pow(2.0, order) - 1.0)
                                        : std::numeric_limits<double>::quiet_NaN();
  o.values["band_width_relative_change_finest"] = {d_fine / w[2], 0};
  o.values["band_width_observed_order"] = {order, 0};
  o.values["band_width_extrapolated"] = {extrapolated, std::abs(extrapolated - w[2])};
  o.values["band_width_finest_relative_error_estimate"] = {std::abs(extrapolated - w[2]) / w[2], 0};

  // Torque relaxation on the finest mesh: the wall and reaction torques agree; after the stop,
  // over [t_b, t_rest] after it, ln T against ln(t / t_b) (power law, Eq. 28) and T against
  // ln(t / t_b) (logarithmic, Eq. 30), and the curvature of ln T that tells them apart.
  const Torque q = read_torque(files[2]);
  std::size_t i_stop = 0;
  double worst = 0;
  for (std::size_t i = 0; i < q.t.size(); ++i) {
    if (q.t[i] <= t_steady + 1e-9)
      i_stop = i;
    worst = std::max(worst, std::abs(q.wall[i] - q.reaction[i]) /
                                std::max(std::abs(q.reaction[i]), 1e-300));
  }
  o.values["torque_wall_vs_reaction_max_rel"] = {worst, 0};
  const double T_steady = q.wall[i_stop];
  std::vector<double> ts, y;
  for (std::size_t i = i_stop; i < q.t.size(); ++i) {
    const double s = q.t[i] - t_steady;
    if (s >= t_b - 1e-9) {
      ts.push_back(s);
      y.push_back(q.wall[i]);
    }
  }
  const double T_b = y.front();
  const RelaxationFits f = relaxation_fits(ts, y, t_b);
  o.values["torque_steady"] = {T_steady, 0};
  o.values["torque_fast_drop_fraction"] = {1.0 - T_b / T_steady, 0};
  o.values["torque_relative_decay_after_t_b"] = {1.0 - y.back() / T_b, 0};
  o.values["torque_power_law_exponent"] = {f.c_l, 0};
  o.values["torque_power_law_exponent_over_c_l"] = {f.c_l / c_l.value, 0};
  o.values["torque_log_law_coefficient"] = {f.c_log, 0};
  o.values["torque_rms_residual_power"] = {f.rms_power, 0};
  o.values["torque_rms_residual_log"] = {f.rms_log, 0};
  o.values["torque_ln_curvature"] = {f.curvature, 0};
  o.values["torque_ln_curvature_log_law_expectation"] = {-0.5 * f.c_log * f.c_log, 0};

  // Loops: lock-in of the torque against the angle over whole cycles after the first, on the
  // torque's own background (T = c0 + c1 (t - t_mid) + a sin + b cos). With
  // Omega = Omega_0 sin(w t) the oscillating angle is -(Omega_0 / w) cos(w t): the in-phase part
  // -b, the quadrature part a, the lag atan2(a, -b), the work per cycle pi (Omega_0 / w) a.
  const Torque k = read_torque(osc_file);
  const double wv = 2 * pi / period, phi0 = omega / wv;
  std::vector<double> lags, works;
  for (int c = 1; c < cycles; ++c) {
    const double a = t_steady + c * period, b = a + period, tm = 0.5 * (a + b);
    std::vector<std::array<double, 5>> rows;
    for (std::size_t i = 0; i < k.t.size(); ++i)
      if (k.t[i] > a + 1e-9 && k.t[i] <= b + 1e-9) {
        // Backward Euler: the torque of a step belongs to its end, the drive to its middle.
        const double s = k.t[i] - t_steady;
        rows.push_back(
            {1.0, (k.t[i] - tm) / period, std::sin(wv * s), std::cos(wv * s), k.wall[i]});
      }
    Eigen::MatrixXd M(Eigen::Index(rows.size()), 4);
    Eigen::VectorXd v(Eigen::Index(rows.size()));
    for (std::size_t i = 0; i < rows.size(); ++i) {
      for (int j = 0; j < 4; ++j)
        M(Eigen::Index(i), j) = rows[i][std::size_t(j)];
      v(Eigen::Index(i)) = rows[i][4];
    }
    const Eigen::VectorXd p = M.colPivHouseholderQr().solve(v);
    lags.push_back(std::atan2(p(2), -p(3)));
    works.push_back(pi * phi0 * p(2));
  }
  o.values["loop_lag"] = replica_mean(lags);
  o.values["loop_work_per_cycle"] = replica_mean(works);
  o.values["loop_angle_amplitude"] = {phi0, 0};

  std::ofstream(ctx.work_dir / "files.txt") << files[0] << "\n"
                                            << files[1] << "\n"
                                            << files[2] << "\n"
                                            << osc_file << "\n";
  o.notes.push_back(
      "Planar annulus R_i = 20, R_o = 40, dynamic with the DEM's density 0.6 x 3/(4 pi) = 0.143, "
      "FE_Q(2), 8 coarse radial cells graded toward the inner wall, each split into 2, 4, 8 "
      "(quick; paper 4, 8, 16) equal radial cells (h halves everywhere, at the band edge too), "
      "the wall cells refined twice more; Omega = 0.05 for 20 time units, dt = 0.02, stopped, "
      "then perturbed rest with the law's slow rates (c_p, c_f measured on case 10's kicked "
      "branches, enduring fit --perturbed). Band "
      "width: where |shear rate| first falls below 0.1 of its maximum, both found on the FE "
      "field at the end of the steady shear; Richardson's observed order and extrapolation from "
      "the three meshes. Loops: T = 1 on the middle mesh.");
  return o;
}

} // namespace enduring::validation
