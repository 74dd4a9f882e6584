// The Couette cell (fem/couette_cell.hpp) against closed forms with the single-cohort
// Jaumann-Maxwell material (fem/maxwell.hpp). Most cases use the planar annulus (free-slip
// bottom, free top: the flow is z-invariant) in the quasi-static limit, where torque balance
// gives sigma_rtheta = -T / (2 pi r^2 H) exactly and
//   - at small Weissenberg number the torque obeys dT/dt + T/tau = K G Omega,
//     K = 4 pi H / (R_i^-2 - R_o^-2) (fem/README.md derives it);
//   - at any Weissenberg number the steady profile is viscometric:
//     |sigma_rtheta| = G tau |gamma| / (1 + tau^2 gamma^2), gamma = r d(u/r)/dr, which the test
//     integrates to the exact profile and torque;
//   - after the stop T decays as exp(-t/tau).
// Also: h-convergence at the theoretical rates for p = 1, 2; rigid co-rotation of both
// cylinders leaves a stressed state unchanged; 1 and 2 MPI ranks give the same torque history.
#include "fem/couette_cell.hpp"
#include "fem/maxwell.hpp"

#include "common/units.hpp"

#include <deal.II/base/convergence_table.h>
#include <deal.II/base/mpi.h>

#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <sstream>

using namespace enduring;
using namespace enduring::fem;
using enduring::units::pi;

namespace {

bool root() {
  return dealii::Utilities::MPI::this_mpi_process(MPI_COMM_WORLD) == 0;
}

constexpr double G = 1.0, tau = 1.0;

std::shared_ptr<const Material> maxwell(double relaxation_time = tau) {
  MaxwellParameters m;
  m.shear_modulus = G;
  m.relaxation_time = relaxation_time;
  return std::make_shared<JaumannMaxwell>(m);
}

// The planar annulus R_i = 1, R_o = 2, H = 0.25, quasi-static, Q2 on 16 x 1 cells.
CellParameters annulus(const std::string& schedule, double dt) {
  CellParameters p;
  p.inner_radius = 1.0;
  p.outer_radius = 2.0;
  p.height = 0.25;
  p.radial_cells = 16;
  p.axial_cells = 1;
  p.degree = 2;
  p.bottom = BottomWall::free_slip;
  p.time_step = dt;
  p.drive = Schedule::parse(schedule, DrivenQuantity::angular_velocity);
  return p;
}

double torque_constant(const CellParameters& p) { // K
  return 4.0 * pi * p.height /
         (1.0 / (p.inner_radius * p.inner_radius) - 1.0 / (p.outer_radius * p.outer_radius));
}

std::vector<StepReport> run(CouetteCell& cell) {
  std::vector<StepReport> out;
  while (!cell.finished())
    out.push_back(cell.step());
  return out;
}

// Composite 8-point Gauss-Legendre quadrature of f over [a, b].
template <typename F> double integrate(F&& f, double a, double b, int pieces = 64) {
  static const double x[4] = {0.1834346424956498, 0.5255324099163290, 0.7966664774136267,
                              0.9602898564975363};
  static const double w[4] = {0.3626837833783620, 0.3137066458778873, 0.2223810344533745,
                              0.1012285362903763};
  double sum = 0.0;
  const double h = (b - a) / pieces;
  for (int k = 0; k < pieces; ++k) {
    const double c = a + (k + 0.5) * h;
    for (int i = 0; i < 4; ++i)
      sum += 0.5 * h * w[i] * (f(c - 0.5 * h * x[i]) + f(c + 0.5 * h * x[i]));
  }
  return sum;
}

// The exact steady viscometric Couette flow of the corotational Maxwell fluid in the planar
// annulus: torque balance |sigma_rtheta| = T / (2 pi r^2 H) and the small-rate branch of
// G x / (1 + x^2) = |sigma_rtheta|, x = tau |gamma|; Omega = int |gamma| / r dr fixes T.
struct Viscometric {
  double Ri, Ro, H, torque = 0.0;
  double x_of(double r) const {
    const double s = torque / (2 * pi * r * r * H);
    return s == 0.0 ? 0.0 : (G - std::sqrt(G * G - 4 * s * s)) / (2 * s);
  }
  double gamma(double r) const { return -x_of(r) / tau; }
  double omega() const {
    return integrate([&](double r) { return x_of(r) / (tau * r); }, Ri, Ro);
  }
  double velocity(double r) const {
    return r * integrate([&](double s) { return x_of(s) / (tau * s); }, r, Ro);
  }
  Viscometric(double ri, double ro, double h, double Omega) : Ri(ri), Ro(ro), H(h) {
    double lo = 0.0, hi = pi * Ri * Ri * H * G; // |sigma| <= G/2 on the small-rate branch
    for (int i = 0; i < 200 && hi - lo > 1e-15 * hi; ++i) {
      torque = 0.5 * (lo + hi);
      (omega() < Omega ? lo : hi) = torque;
    }
  }
};

} // namespace

TEST(Couette, LinearTorqueLawStartupAndStop) {
  // Omega = 1e-3: Wi = tau |gamma(R_i)| = 2.7e-3. With a piecewise-constant Omega the discrete
  // torque law is exact at the step ends, so only the space and O(Wi^2) errors remain.
  const double omega = 1e-3, t_s = 3.0;
  const CellParameters p = annulus("steady(rate=1e-3, duration=3); stop(duration=2)", 0.01);
  CouetteCell cell(MPI_COMM_WORLD, p, maxwell());
  const auto history = run(cell);
  const double K = torque_constant(p), T_inf = K * G * tau * omega;
  double reaction = 0.0, wall = 0.0, decay = 0.0;
  for (std::size_t n = 0; n < history.size(); ++n) {
    const auto& h = history[n];
    const double exact = h.time <= t_s + 1e-12
                             ? T_inf * (1 - std::exp(-h.time / tau))
                             : T_inf * (1 - std::exp(-t_s / tau)) * std::exp(-(h.time - t_s) / tau);
    reaction = std::max(reaction, std::abs(h.torque_reaction - exact) / T_inf);
    wall = std::max(wall, std::abs(h.torque_wall - exact) / T_inf);
    if (h.time > t_s + 1e-12)
      decay = std::max(decay, std::abs(h.torque_reaction / history[n - 1].torque_reaction -
                                       std::exp(-p.time_step / tau)));
  }
  if (root())
    std::cout << "linear torque law: max |T - T_exact| / T_inf: reaction " << reaction << ", wall "
              << wall << "; decay ratio error " << decay << "\n";
  EXPECT_LT(reaction, 1e-4);
  EXPECT_LT(wall, 1e-3);
  EXPECT_LT(decay, 1e-10);
}

TEST(Couette, OscillatoryTorqueAmplitudeAndPhaseLag) {
  // Omega = Omega_0 sin(w t) with w tau = 1: the torque settles to
  // K G tau Omega_0 / sqrt(1 + (w tau)^2) sin(w t - delta), tan delta = w tau. The start-up
  // transient has decayed to e^{-4 pi} = 3.5e-6 by the last of three periods, which is fitted.
  const double omega0 = 1e-3, w = 1.0 / tau, period = 2 * pi / w;
  const int per_period = 400;
  const CellParameters p =
      annulus("oscillate(amplitude=1e-3, period=" + std::to_string(period) + ", cycles=3)",
              period / per_period);
  CouetteCell cell(MPI_COMM_WORLD, p, maxwell());
  const auto history = run(cell);
  // Least-squares fit T = A sin(w t) + B cos(w t) over the last period.
  double ss = 0, sc = 0, cc = 0, ts = 0, tc = 0;
  for (std::size_t n = history.size() - per_period; n < history.size(); ++n) {
    const double s = std::sin(w * history[n].time), c = std::cos(w * history[n].time);
    const double T = history[n].torque_reaction;
    ss += s * s;
    sc += s * c;
    cc += c * c;
    ts += T * s;
    tc += T * c;
  }
  const double det = ss * cc - sc * sc;
  const double A = (ts * cc - tc * sc) / det, B = (tc * ss - ts * sc) / det;
  const double amplitude = std::hypot(A, B), lag = std::atan2(-B, A);
  const double K = torque_constant(p);
  const double amplitude_exact = K * G * tau * omega0 / std::sqrt(1 + w * w * tau * tau);
  const double lag_exact = std::atan(w * tau);
  if (root())
    std::cout << "oscillation: amplitude relative error " << amplitude / amplitude_exact - 1
              << ", phase lag error " << lag - lag_exact << " rad\n";
  EXPECT_LT(std::abs(amplitude / amplitude_exact - 1), 1e-4);
  EXPECT_LT(std::abs(lag - lag_exact), 1e-4);
}

TEST(Couette, SteadyViscometricProfileAndStopAtWi03) {
  const double omega = 0.11; // Wi = tau |gamma(R_i)| = 0.30
  const double t_s = 25.0;
  CellParameters p = annulus("steady(rate=0.11, duration=25); stop(duration=1)", 0.05);
  CouetteCell cell(MPI_COMM_WORLD, p, maxwell());
  std::vector<StepReport> history;
  while (cell.time() < t_s - 1e-12)
    history.push_back(cell.step());
  const Viscometric exact(p.inner_radius, p.outer_radius, p.height, omega);
  const double T = history.back().torque_reaction;
  const auto profile = cell.radial_profile(0.5 * p.height, 50);
  double du = 0.0, dg = 0.0, ds = 0.0;
  for (const auto& pt : profile) {
    du = std::max(du, std::abs(pt.velocity - exact.velocity(pt.r)) / (omega * p.inner_radius));
    dg = std::max(dg, std::abs(pt.shear_rate - exact.gamma(pt.r)) / std::abs(exact.gamma(1.0)));
    ds =
        std::max(ds, std::abs(pt.stress_rtheta + exact.torque / (2 * pi * pt.r * pt.r * p.height)) /
                         (exact.torque / (2 * pi * p.height)));
  }
  const double wi = tau * std::abs(exact.gamma(p.inner_radius));
  if (root())
    std::cout << "viscometric Wi " << wi << ": torque relative error (reaction) "
              << T / exact.torque - 1 << ", (wall) "
              << history.back().torque_wall / exact.torque - 1 << "; max profile errors: u " << du
              << ", gamma " << dg << ", sigma_rtheta " << ds << "\n";
  EXPECT_GT(wi, 0.29);
  EXPECT_LT(std::abs(T / exact.torque - 1), 1e-4);
  EXPECT_LT(du, 1e-4);
  EXPECT_LT(dg, 1e-3);
  EXPECT_LT(ds, 1e-3);
  // After the stop the quasi-static cell is at rest and T decays as exp(-t/tau) exactly.
  double decay = 0.0, previous = T;
  while (!cell.finished()) {
    const double Tn = cell.step().torque_reaction;
    decay = std::max(decay, std::abs(Tn / previous - std::exp(-p.time_step / tau)));
    previous = Tn;
  }
  EXPECT_LT(decay, 1e-10);
}

TEST(Couette, StopDecaysAsExpMinusTOverTauAtEveryWeissenbergNumber) {
  // After the stop the quasi-static cell is at rest (u = 0 is the exact solution: the relaxed
  // stress e^{-t/tau} sigma(t_s) is still in balance, and only sigma_rtheta enters it), so the
  // torque decays as T(t_s) e^{-(t - t_s)/tau} whatever the stress was at the stop: at
  // Wi = tau |gamma(R_i)| = 0.01 (linear), 0.3 (the viscometric regime, normal stresses
  // ~Wi^2) and 2 (corotational start-up beyond the flow curve's maximum at Wi = 1; stopped
  // at a wall strain of 0.6, before the start-up overshoot). The shear lasts 0.3 tau
  // (Wi 2) or 2 tau; the decay is followed for 3 tau. Bound: the solver's 1e-10 (Newton,
  // of the velocity scale) in u gives ~1e-10 of T in the torque; the relaxation itself is
  // exact per step.
  for (const double wi : {0.01, 0.3, 2.0}) {
    // Newtonian start: gamma(R_i) = 2 Omega R_o^2 / (R_o^2 - R_i^2) = 8/3 Omega.
    const double omega = wi / (tau * 8.0 / 3.0), t_s = wi > 1 ? 0.3 * tau : 2.0 * tau;
    std::ostringstream schedule;
    schedule.precision(17);
    schedule << "steady(rate=" << omega << ", duration=" << t_s << "); stop(duration=" << 3 * tau
             << ")";
    const CellParameters p = annulus(schedule.str(), 0.05);
    CouetteCell cell(MPI_COMM_WORLD, p, maxwell());
    std::vector<StepReport> history;
    while (cell.time() < t_s - 1e-12)
      history.push_back(cell.step());
    const double T_s = history.back().torque_reaction;
    const auto profile = cell.radial_profile(0.5 * p.height, 200);
    const double wall_wi = tau * std::abs(profile.front().shear_rate);
    double worst = 0.0, u_max = 0.0;
    while (!cell.finished()) {
      const StepReport& s = cell.step();
      worst = std::max(worst, std::abs(s.torque_reaction / T_s - std::exp(-(s.time - t_s) / tau)));
      worst = std::max(worst, std::abs(s.torque_wall / history.back().torque_wall -
                                       std::exp(-(s.time - t_s) / tau)));
    }
    for (const auto& pt : cell.radial_profile(0.5 * p.height, 50))
      u_max = std::max(u_max, std::abs(pt.velocity));
    if (root())
      std::cout << "stop at Wi " << wall_wi << ": max |T / T(t_s) - exp(-(t - t_s)/tau)| " << worst
                << " over 3 tau, max |u| at rest " << u_max << "\n";
    EXPECT_NEAR(wall_wi, wi, 0.35 * wi); // the wall rate at the stop, near the nominal Wi
    EXPECT_LT(worst, 1e-9) << "Wi " << wi;
    EXPECT_LT(u_max, 1e-9 * omega * p.inner_radius) << "Wi " << wi;
  }
}

TEST(Couette, HConvergenceAtTheoreticalRates) {
  // Linear regime (Omega = 1e-4): the velocity is the Newtonian Couette profile
  // u = Omega R_i^2 (R_o^2 - r^2) / (r (R_o^2 - R_i^2)) at every step. Rates: p + 1 for the
  // velocity in L2, p for the shear rate in L2, p for the wall torque, 2p for the reaction.
  const double omega = 1e-4, Ri = 1.0, Ro = 2.0;
  const double B = omega * Ri * Ri * Ro * Ro / (Ro * Ro - Ri * Ri), A = -B / (Ro * Ro);
  const auto u = [&](double r, double) { return A * r + B / r; };
  const auto g = [&](double r, double) { return -2 * B / (r * r); };
  for (unsigned degree : {1u, 2u}) {
    dealii::ConvergenceTable table;
    std::vector<double> eu, eg, et_reaction, et_wall;
    for (unsigned cells : {4u, 8u, 16u, 32u}) {
      CellParameters p = annulus("steady(rate=1e-4, duration=0.3)", 0.1);
      p.degree = degree;
      p.radial_cells = cells;
      CouetteCell cell(MPI_COMM_WORLD, p, maxwell());
      run(cell);
      const FieldErrors e = cell.errors(u, g);
      const double T_exact = torque_constant(p) * G * tau * omega * (1 - std::exp(-0.3 / tau));
      eu.push_back(e.velocity_l2 / (omega * Ri));
      eg.push_back(e.shear_rate_l2 / omega);
      table.add_value("cells", cells);
      table.add_value("u_L2", eu.back());
      table.add_value("gamma_L2", eg.back());
      et_reaction.push_back(std::abs(cell.last().torque_reaction / T_exact - 1));
      et_wall.push_back(std::abs(cell.last().torque_wall / T_exact - 1));
      table.add_value("T_reaction", et_reaction.back());
      table.add_value("T_wall", et_wall.back());
    }
    for (const char* c : {"u_L2", "gamma_L2", "T_reaction", "T_wall"}) {
      table.set_scientific(c, true);
      table.evaluate_convergence_rates(c, dealii::ConvergenceTable::reduction_rate_log2);
    }
    if (root()) {
      std::cout << "h-convergence, p = " << degree << "\n";
      table.write_text(std::cout);
    }
    EXPECT_NEAR(std::log2(eu[2] / eu[3]), degree + 1.0, 0.1) << "p = " << degree;
    EXPECT_NEAR(std::log2(eg[2] / eg[3]), degree, 0.1) << "p = " << degree;
    // The two torques (fem/README.md): from the wall stress at rate p, from the residual (the
    // weak form tested with the wall's unit function, superconvergent) at rate 2p.
    EXPECT_NEAR(std::log2(et_wall[2] / et_wall[3]), degree, 0.1) << "p = " << degree;
    EXPECT_NEAR(std::log2(et_reaction[2] / et_reaction[3]), 2.0 * degree, 0.2) << "p = " << degree;
  }
}

TEST(Couette, RigidCorotationKeepsStressInBasisComponents) {
  // Shear to build stress, then turn both cylinders together with an oscillating Omega: the
  // material rotates rigidly, L_eff = 0, so the basis components of the stress only relax,
  // sigma(t) = exp(-(t - t_s)/tau) sigma(t_s) at every quadrature point: no new stress, and
  // none lost to a spurious spin. The reaction torque follows the same factor.
  const double slow = 5.0, t_s = 2.0;
  CellParameters p =
      annulus("steady(rate=0.1, duration=2); oscillate(amplitude=0.5, period=1, cycles=2)", 0.05);
  p.axial_cells = 2;
  CouetteCell cell(MPI_COMM_WORLD, p, maxwell(slow));
  while (cell.time() < t_s - 1e-12)
    cell.step();
  const double T_s = cell.last().torque_reaction;
  std::vector<Mat3> before;
  double scale = 0.0;
  cell.for_each_local_stress([&](double, double, const Mat3& s) {
    before.push_back(s);
    scale = std::max(scale, s.norm());
  });
  cell.set_outer_wall(OuterWall::co_rotating);
  double worst = 0.0, torque = 0.0, spin = 0.0;
  while (!cell.finished()) {
    const StepReport& h = cell.step();
    const double a = std::exp(-(h.time - t_s) / slow);
    std::size_t q = 0;
    cell.for_each_local_stress([&](double, double, const Mat3& s) {
      worst = std::max(worst, (s - a * before[q++]).norm());
    });
    torque = std::max(torque, std::abs(h.torque_reaction - a * T_s) / T_s);
    for (const auto& pt : cell.radial_profile(0.5 * p.height, 7))
      spin = std::max(spin, std::abs(pt.velocity / pt.r - h.angular_velocity) / 0.5);
  }
  worst = dealii::Utilities::MPI::max(worst, MPI_COMM_WORLD);
  if (root())
    std::cout << "rigid co-rotation: max |sigma - a sigma_s| / max|sigma_s| " << worst / scale
              << ", torque " << torque << ", |u/r - Omega| / Omega_0 " << spin << "\n";
  // Bounds: the solver's tolerances (linear 1e-12 of the forces, Newton 1e-10 of the
  // velocity) leave ~1e-11 in the velocity; a spin error would rotate the stress by ~Omega dt,
  // i.e. 1e-2 relative.
  EXPECT_GT(scale, 0.05);
  EXPECT_LT(worst / scale, 1e-10);
  EXPECT_LT(torque, 1e-10);
  EXPECT_LT(spin, 1e-10);
}

TEST(Couette, TorqueDrivenCreepMatchesDiscreteTorqueLaw) {
  // A constant torque T_0 (uniform wall traction; quasi-static, small rate): the first step
  // carries the elastic jump, then Omega = T_0 / (K G tau). The discrete law
  // T_{n+1} = a T_n + K G tau (1 - a) Omega_n, a = exp(-dt/tau) gives the angle exactly.
  CellParameters p = annulus("steady(rate=1e-3, duration=1)", 0.1);
  p.drive = Schedule::parse("steady(rate=1e-3, duration=1)", DrivenQuantity::torque);
  CouetteCell cell(MPI_COMM_WORLD, p, maxwell());
  const auto history = run(cell);
  const double K = torque_constant(p), T0 = 1e-3, dt = p.time_step;
  const double a = std::exp(-dt / tau);
  double angle = 0.0, worst_angle = 0.0, worst_torque = 0.0;
  for (std::size_t n = 0; n < history.size(); ++n) {
    angle += n == 0 ? T0 / (K * G * tau * (1 - a)) * dt : T0 / (K * G * tau) * dt;
    worst_angle = std::max(worst_angle, std::abs(history[n].angle / angle - 1));
    worst_torque = std::max(worst_torque, std::abs(history[n].torque_reaction / T0 - 1));
  }
  if (root())
    std::cout << "torque-driven: angle relative error " << worst_angle << ", reaction/applied - 1 "
              << worst_torque << "\n";
  EXPECT_LT(worst_angle, 1e-6);
  EXPECT_LT(worst_torque, 1e-9);
}

TEST(Couette, SameTorqueHistoryOnOneAndAllRanks) {
  // A cell with every feature on (no-slip bottom, inertia, graded mesh with a refined inner
  // wall, Wi ~ 0.3, start, stop; then a torque-driven run) on MPI_COMM_WORLD and on one rank
  // (MPI_COMM_SELF) must give the same torque history to solver tolerance.
  CellParameters p;
  p.radial_cells = 6;
  p.axial_cells = 3;
  p.radial_grading = 2.0;
  p.inner_wall_refinements = 1;
  p.density = 0.5;
  p.time_step = 0.05;
  for (auto quantity : {DrivenQuantity::angular_velocity, DrivenQuantity::torque}) {
    p.drive = Schedule::parse("steady(rate=0.1, duration=1); stop(duration=0.5)", quantity);
    CouetteCell world(MPI_COMM_WORLD, p, maxwell());
    CouetteCell self(MPI_COMM_SELF, p, maxwell());
    const auto hw = run(world), hs = run(self);
    ASSERT_EQ(hw.size(), hs.size());
    const auto pw = world.radial_profile(0.3, 40), ps = self.radial_profile(0.3, 40);
    double profile = 0.0;
    for (std::size_t k = 0; k < pw.size(); ++k)
      profile = std::max({profile, std::abs(pw[k].velocity - ps[k].velocity),
                          std::abs(pw[k].shear_rate - ps[k].shear_rate),
                          std::abs(pw[k].stress_rtheta - ps[k].stress_rtheta),
                          std::abs(pw[k].stress_thetaz - ps[k].stress_thetaz)});
    EXPECT_LT(profile, 1e-10);
    double scale = 0.0, diff = 0.0;
    for (std::size_t n = 0; n < hw.size(); ++n) {
      scale = std::max(scale, std::abs(hs[n].torque_reaction));
      diff = std::max({diff, std::abs(hw[n].torque_reaction - hs[n].torque_reaction),
                       std::abs(hw[n].torque_wall - hs[n].torque_wall),
                       std::abs(hw[n].angle - hs[n].angle)});
    }
    if (root())
      std::cout << dealii::Utilities::MPI::n_mpi_processes(MPI_COMM_WORLD) << " ranks vs 1 ("
                << to_string(quantity) << ", " << world.n_dofs() << " dofs): max difference "
                << diff << " (torque scale " << scale << ")\n";
    EXPECT_LT(diff, 1e-9 * scale);
  }
}

TEST(Couette, StartAndStopConvergeOnAFineWallMesh) {
  // Regression: the Maxwell cell of `enduring bench fem --maxwell` (131841 dofs) diverged in
  // its first step. With the new wall velocity set on the previous field, the whole jump
  // Omega R_i sat in the first node layer, gamma ~ Omega R_i / h: here ~90, gamma dt ~ 17,
  // where the Jaumann update turns the stress away (d sigma_rtheta / d gamma < 0), the
  // Jacobian is indefinite and AMG-GMRES diverged. Newton's first update now carries the wall
  // change through the tangent (the predictor). Also checked: the linear solver's tolerance is
  // on the true residual, relative to the forces near Newton's convergence (relative to the
  // tiny right-hand side alone GMRES stalled at its restart length). At the stop the
  // quasi-static cell comes to rest and the torque decays by exactly e^{-dt/tau} per step.
  CellParameters p = annulus("steady(rate=0.1, duration=0.6); stop(duration=0.6)", 0.2);
  p.radial_cells = 32;
  p.radial_grading = 8.0;
  p.inner_wall_refinements = 2;
  CouetteCell cell(MPI_COMM_WORLD, p, maxwell());
  unsigned newton = 0;
  double linear = 0.0; // GMRES iterations per Newton iteration, the worst step
  std::vector<StepReport> history;
  while (!cell.finished()) {
    ASSERT_NO_THROW(history.push_back(cell.step())) << "t = " << cell.time();
    newton = std::max(newton, history.back().newton_iterations);
    linear = std::max(linear, double(history.back().linear_iterations) /
                                  std::max(1u, history.back().newton_iterations));
  }
  ASSERT_EQ(history.size(), 6u);
  double decay = 0.0;
  for (std::size_t n = 4; n < history.size(); ++n)
    decay = std::max(decay, std::abs(history[n].torque_reaction / history[n - 1].torque_reaction -
                                     std::exp(-p.time_step / tau)));
  // The level: the linear torque law at t = 0.6, K G tau Omega (1 - e^{-0.6}); the corotational
  // law's correction at Wi <= 0.27 after 0.6 tau is O(Wi^2 (t/tau)^2) ~ 2 % at most (0.16 %
  // measured), the space and time errors are far below.
  const double linear_law = torque_constant(p) * G * tau * 0.1 * (1 - std::exp(-0.6 / tau));
  if (root())
    std::cout << "fine wall mesh (" << cell.n_dofs() << " dofs): max Newton " << newton
              << ", GMRES per Newton iteration <= " << linear << ", decay ratio error " << decay
              << ", T(0.6) / linear law " << history[2].torque_reaction / linear_law << "\n";
  EXPECT_LE(newton, 5u);
  EXPECT_LT(linear, 30.0); // a stall runs into the restart length, 100
  EXPECT_LT(decay, 1e-10);
  EXPECT_NEAR(history[2].torque_reaction / linear_law, 1.0, 0.02);
}

TEST(Couette, MaximumStrainIncrementCutsTheStartUpStep) {
  // CellParameters::max_strain_increment (Solver/Maximum strain increment) on the fine wall
  // mesh above: its converged first step has |L| dt = 0.053 at the wall. With a limit of 0.01
  // that step is cut (failed attempts, sub-steps) until every committed sub-step is below it,
  // and its torque at t = 0.2 is closer to a run with 64 times smaller steps (the
  // time-converged reference) than the uncut step's. A limit no step reaches changes nothing
  // (bitwise).
  auto cell_params = [](double dt, double limit) {
    CellParameters p = annulus("steady(rate=0.1, duration=0.2)", dt);
    p.radial_cells = 32;
    p.radial_grading = 8.0;
    p.inner_wall_refinements = 2;
    p.max_strain_increment = limit;
    p.min_time_step = dt / 1024; // the command line's default: cut, do not throw
    return p;
  };
  auto final_report = [](const CellParameters& p) {
    CouetteCell cell(MPI_COMM_WORLD, p, maxwell());
    StepReport first, last;
    bool is_first = true;
    while (!cell.finished()) {
      last = cell.step();
      if (is_first)
        first = last;
      is_first = false;
    }
    return std::pair{first, last};
  };
  const auto [cut_first, cut] = final_report(cell_params(0.2, 0.01));
  const auto [plain_first, plain] = final_report(cell_params(0.2, 0.0));
  const auto [same_first, same] = final_report(cell_params(0.2, 1e9));
  const auto [fine_first, fine] = final_report(cell_params(0.2 / 64, 0.0));
  if (root())
    std::cout << "start-up torque at t = 0.2: cut " << cut.torque_reaction << " ("
              << cut_first.substeps << " sub-steps, " << cut_first.failed_attempts
              << " cut attempts, smallest " << cut_first.min_substep << "), uncut "
              << plain.torque_reaction << ", dt / 64 " << fine.torque_reaction << "\n";
  EXPECT_GT(cut_first.failed_attempts, 0u);
  EXPECT_GT(cut_first.substeps, 1u);
  EXPECT_EQ(plain_first.substeps, 1u);
  EXPECT_EQ(same.torque_reaction, plain.torque_reaction);
  EXPECT_LT(std::abs(cut.torque_reaction - fine.torque_reaction),
            std::abs(plain.torque_reaction - fine.torque_reaction));
}

TEST(Couette, RobustSolveUpToTheOnsetOfLocalization) {
  // The long-age closure tau = c_s / gamma_eq (Eq. 23) makes the steady stress rate
  // independent, G c_s / (1 + c_s^2): the quasi-static cell loads elastically, the wall
  // reaches the plateau first and the flow localizes there, where d sigma_rtheta / d gamma
  // collapses (and turns negative past the corotational overshoot). Without cutting, line
  // search and the direct fallback the step to t = 0.5 fails; with them the cell gets closer
  // to the plateau, T = 2 pi R_i^2 H G c_s / (1 + c_s^2), and then stops with the diagnostic:
  // at the plateau the quasi-static incremental problem is singular (tangent ~ 0 in the
  // wall layer, the band has no width to select), which no solver fixes (fem/README.md,
  // "Robust solve"). The closest honest test of "runs through the onset": it does not.
  const double c_s = 0.5;
  MaxwellParameters m;
  m.shear_modulus = G;
  m.relaxation = MaxwellParameters::Relaxation::rate;
  m.c_s = c_s;
  const auto law = std::make_shared<JaumannMaxwell>(m);
  CellParameters p = annulus("steady(rate=0.5, duration=4)", 0.1);
  p.radial_cells = 32;
  p.radial_grading = 8.0;
  p.inner_wall_refinements = 2;
  const double plateau =
      2 * pi * p.inner_radius * p.inner_radius * p.height * G * c_s / (1 + c_s * c_s);
  // Runs to the end or the first failure; returns the failure and the time reached (the
  // last converged sub-step).
  const auto attempt = [&](const CellParameters& q, std::vector<StepReport>& history) {
    CouetteCell cell(MPI_COMM_WORLD, q, law);
    try {
      while (!cell.finished())
        history.push_back(cell.step());
    } catch (const std::runtime_error& e) {
      if (root())
        std::cout << "plateau law: " << e.what() << "\n";
      return std::make_pair(std::string(e.what()), cell.time());
    }
    return std::make_pair(std::string(), cell.time());
  };
  CellParameters plain = p;
  plain.min_time_step = 0.0;
  plain.line_search = false;
  plain.direct_solver_max_dofs = 0;
  std::vector<StepReport> failed, robust;
  const auto [plain_error, plain_time] = attempt(plain, failed);
  EXPECT_NE(plain_error, "");
  p.min_time_step = p.time_step / 1024;
  const auto [error, time] = attempt(p, robust);
  ASSERT_GE(robust.size(), 1u);
  const StepReport& last = robust.back();
  if (root())
    std::cout << "plateau law: " << robust.size() << " steps with the robust solve, T / plateau "
              << last.torque_wall / plateau << " (wall), " << last.torque_reaction / plateau
              << " (reaction)\n";
  if (root())
    std::cout << "plateau law: reached t = " << plain_time << " without, " << time
              << " with the robust solve\n";
  // The plain solve fails in the step to t = 0.5 (measured: its linear solve at t = 0.4);
  // the robust one gets further into it, to where the tangent at the wall is ~0.
  EXPECT_GT(time, plain_time + 0.5 * p.time_step);
  // The torque from the wall stress and from the reaction agree (space error), and at the
  // last grid step before the failure (t = 0.4) the torque is near the plateau (0.927
  // measured; the elastic load is G gamma t with gamma ~ 0.5 at the wall, so the wall stress
  // reaches the plateau about when the run stops).
  EXPECT_NEAR(last.torque_reaction / last.torque_wall, 1.0, 1e-3);
  EXPECT_GT(last.torque_wall / plateau, 0.9);
  EXPECT_LT(last.torque_wall / plateau, 1.0);
  // Documented behaviour at the singular point: the failure names the collapsed tangent.
  EXPECT_NE(error.find("smallest d sigma_rtheta / d L_theta_r"), std::string::npos) << error;
}

TEST(Couette, ShearBandWidth) {
  // |gamma| = e^{-(r - R_i)/w} sampled from r_0 = 1.0025 falls to 10 % of its maximum (at r_0)
  // at r_0 + w ln 10.
  std::vector<ProfilePoint> profile(200);
  for (std::size_t k = 0; k < profile.size(); ++k) {
    profile[k].r = 1.0 + (k + 0.5) / 200.0;
    profile[k].shear_rate = -std::exp(-(profile[k].r - 1.0) / 0.1);
  }
  EXPECT_NEAR(shear_band_width(profile, 0.1, 1.0, 2.0), 0.0025 + 0.1 * std::log(10.0), 1e-5);
  for (auto& pt : profile)
    pt.shear_rate = 1.0; // no band: the whole gap
  EXPECT_EQ(shear_band_width(profile, 0.1, 1.0, 2.0), 1.0);
}

namespace {

class RankFailurePrinter : public ::testing::EmptyTestEventListener {
public:
  explicit RankFailurePrinter(unsigned rank) : rank_(rank) {}
  // The name is kept from OnTestStart: OnTestPartResult runs under gtest's lock, and asking
  // UnitTest::current_test_info() there deadlocks (it did, on the first failure on rank 1).
  void OnTestStart(const ::testing::TestInfo& info) override { test_ = info.name(); }
  void OnTestPartResult(const ::testing::TestPartResult& r) override {
    if (r.failed())
      std::cerr << "[rank " << rank_ << "] " << test_ << ": "
                << (r.file_name() ? r.file_name() : "?") << ":" << r.line_number() << ": "
                << r.summary() << std::endl;
  }

private:
  unsigned rank_;
  std::string test_;
};

} // namespace

int main(int argc, char** argv) {
  dealii::Utilities::MPI::MPI_InitFinalize mpi(argc, argv, 1);
  ::testing::InitGoogleTest(&argc, argv);
  if (!root()) {
    // Other ranks stay quiet except for their failures, which they print with their rank (a
    // failure seen only on rank 1 would otherwise leave nothing but an exit code).
    auto& listeners = ::testing::UnitTest::GetInstance()->listeners();
    delete listeners.Release(listeners.default_result_printer());
    listeners.Append(
        new RankFailurePrinter(dealii::Utilities::MPI::this_mpi_process(MPI_COMM_WORLD)));
  }
  return RUN_ALL_TESTS();
}
