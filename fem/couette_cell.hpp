// The deal.II Couette cell (issue #6): axisymmetric swirl flow u_theta(r, z, t) in the gap
// R_i < r < R_o, 0 < z < H, solved on the meridional half-plane with a quadrature-point
// material (fem/material.hpp). The derivation of the velocity gradient the material sees, the
// weak form and the torque definitions are in fem/README.md.
//
// One time step reads (CouetteCell::step): boundary values for the step, Newton iterations
// (assemble_system, solve, update), the law evaluated at the converged velocity, torque from
// the wall stress and from the reaction, commit of the quadrature-point state.
#pragma once

#include "common/schedule.hpp"
#include "common/tensor.hpp"
#include "fem/material.hpp"

#include <mpi.h>

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace enduring::fem {

enum class BottomWall { no_slip, free_slip };
enum class OuterWall { fixed, co_rotating };
enum class LinearSolver { cg, gmres };

/// Everything the cell needs, in one consistent unit system (couette_main converts SI input).
struct CellParameters {
  double inner_radius = 1.0; ///< R_i
  double outer_radius = 2.0; ///< R_o
  double height = 1.0;       ///< H
  unsigned radial_cells = 8; ///< coarse cells across the gap
  unsigned axial_cells = 4;  ///< coarse cells over the height
  /// Width of the outermost over the innermost coarse radial cell (geometric grading, >= 1
  /// concentrates cells at the inner wall).
  double radial_grading = 1.0;
  /// Each coarse radial cell whose inner radius is below subdivision_radius (0: every cell) is
  /// split into this many equal radial cells (in r only; the mesh stays a conforming tensor
  /// mesh). Doubling it halves h everywhere in that zone: the refinement study of the
  /// shear-band width (fem/README.md, "Profiles, shear band").
  unsigned radial_subdivisions = 1;
  double subdivision_radius = 0.0;
  unsigned global_refinements = 0;
  unsigned inner_wall_refinements = 0; ///< extra refinements of the cells touching r = R_i
  unsigned degree = 2;                 ///< FE_Q(p)
  BottomWall bottom = BottomWall::no_slip;
  OuterWall outer = OuterWall::fixed;
  double density = 0.0; ///< rho; 0 is the quasi-static cell
  double time_step = 0.01;
  Schedule drive; ///< inner cylinder: angular velocity (Dirichlet) or torque (Neumann)
  LinearSolver linear_solver = LinearSolver::gmres;
  double linear_tolerance = 1e-12; ///< relative to the right-hand side
  double newton_tolerance = 1e-10; ///< on the velocity update, relative to the velocity scale
  unsigned max_newton_iterations = 25;
  /// Robust solve (fem/README.md, "Robust solve"). A step whose Newton iteration or linear
  /// solve fails is retried from the committed state as sub-steps of half the length, down to
  /// min_time_step (0: no cutting, the failure is thrown), the sub-step regrowing by 2 after
  /// each converged sub-step; every step still ends on the regular grid (n + 1) time_step.
  double min_time_step = 0.0;
  /// A converged sub-step whose largest strain increment |L| dt (Frobenius norm of the
  /// velocity gradient: gamma_dot dt in simple shear) over the quadrature points exceeds this
  /// is cut like a failed one (0: no limit). The law's Jaumann rotation by W dt in one step
  /// turns its stress by half of it (docs/theory.md 7), so a large increment at a wall in a
  /// start-up can land Newton on a spurious solution (fem/README.md, "Robust solve").
  double max_strain_increment = 0.0;
  /// Backtracking (Armijo) line search on the residual norm of Newton's corrector updates.
  bool line_search = true;
  /// When AMG-preconditioned Krylov fails, the system is solved by MUMPS (LU) if it has at
  /// most this many dofs (0: never, the failure is thrown).
  std::uint64_t direct_solver_max_dofs = 300000;
};

/// One converged time step. Torques are those the inner cylinder exerts on the material
/// (positive for positive angular velocity), for the full circumference.
struct StepReport {
  double time = 0.0;
  double angular_velocity = 0.0;  ///< mean over the step (inner wall velocity / R_i)
  double angle = 0.0;             ///< inner cylinder angle
  double torque_wall = 0.0;       ///< -2 pi R_i^2 int sigma_rtheta dz from the law at the wall
  double torque_reaction = 0.0;   ///< 2 pi R_i times the residual summed over the wall dofs
  unsigned newton_iterations = 0; ///< over all sub-steps and failed attempts of the step
  unsigned linear_iterations = 0; ///< Krylov iterations, likewise
  unsigned substeps = 1;          ///< converged sub-steps (1: the step was not cut)
  unsigned failed_attempts = 0;   ///< sub-step attempts that failed and were cut
  unsigned direct_solves = 0;     ///< linear systems solved by the MUMPS fallback
  unsigned line_search_cuts = 0;  ///< Newton updates shortened by the line search
  double min_substep = 0.0;       ///< the shortest converged sub-step
  double linear_seconds = 0.0; ///< wall time in the linear solves (AMG setup + Krylov), this rank
  /// CPU seconds of this rank (CLOCK_THREAD_CPUTIME_ID) by phase: the material (Material::step
  /// and advance at the points and wall probes), the rest of the assembly (shape functions,
  /// local matrices, distribution, compress), the AMG setup, the Krylov iterations, and the
  /// whole step. MPI waits count as CPU time (Open MPI polls), so an imbalance shows up in the
  /// phase that waits; the material's share is pure computation.
  struct CpuSeconds {
    double material = 0.0, assembly = 0.0, amg_setup = 0.0, krylov = 0.0, total = 0.0;
  } cpu;
  std::uint64_t local_points = 0; ///< quadrature points and wall probes owned by this rank
};

/// The fields on the line z = const at one radius. Stress components are in the local
/// cylindrical basis (e_r, e_theta, e_z); the stress is the cell-local L2 projection of the
/// quadrature-point stress onto polynomials of degree p - 1.
struct ProfilePoint {
  double r = 0.0;
  double velocity = 0.0;   ///< u_theta
  double shear_rate = 0.0; ///< r d(u_theta/r)/dr
  double stress_rtheta = 0.0, stress_thetaz = 0.0;
  double stress_rr = 0.0, stress_thetatheta = 0.0, stress_zz = 0.0;
};

struct FieldErrors {
  double velocity_l2 = 0.0;   ///< || u_h - u ||_{L2(r dr dz)}
  double shear_rate_l2 = 0.0; ///< || gamma_h - gamma ||_{L2(r dr dz)}, gamma = r d(u/r)/dr
};

/// A prescribed velocity at one point for the step [t0, t1] (its mean over the step): u_theta
/// and its derivatives d u_theta / dr and d u_theta / dz.
struct PrescribedVelocity {
  double u = 0.0, du_dr = 0.0, du_dz = 0.0;
};
/// field(r, z, t0, t1): the prescribed velocity of CouetteCell::step_prescribed().
using VelocityField = std::function<PrescribedVelocity(double r, double z, double t0, double t1)>;

/// The cell's scalars besides mesh, velocity and quadrature-point states (those go to the
/// files of CouetteCell::save()).
struct CellCheckpoint {
  double time = 0.0, angle = 0.0;
  double velocity_scale = 0.0; ///< Newton's velocity scale (largest |u| so far)
  std::uint64_t steps = 0;
  StepReport last;
  std::vector<std::pair<double, std::string>> fields; ///< the .pvd record so far
  unsigned attach_handle = 0; ///< deal.II's handle of the attached cell data
};

/// Memory of the quadrature-point states, summed over all ranks.
struct StateMemory {
  std::uint64_t points = 0; ///< volume quadrature points and inner-wall probes
  std::uint64_t bytes = 0;  ///< MaterialState::bytes() summed
};

class CouetteCell {
public:
  /// Builds mesh, dofs and quadrature-point states; collective over comm.
  CouetteCell(MPI_Comm comm, const CellParameters& p, std::shared_ptr<const Material> material);
  /// Restarts from the files PREFIX* written by save() and the scalars it returned: the same
  /// parameters and material, any number of ranks (the mesh is repartitioned). Collective.
  CouetteCell(MPI_Comm comm, const CellParameters& p, std::shared_ptr<const Material> material,
              const std::string& prefix, const CellCheckpoint& scalars);
  ~CouetteCell();
  CouetteCell(const CouetteCell&) = delete;
  CouetteCell& operator=(const CouetteCell&) = delete;

  /// Advances one time step (the last one is shortened to end on the schedule's end), cut
  /// into sub-steps if needed (CellParameters::min_time_step). Throws std::runtime_error if a
  /// sub-step fails at the minimum length: the cell is then at the last converged sub-step
  /// (time() may be between grid times), the failed attempt's point states reverted.
  const StepReport& step();
  /// Prescribed kinematics, no momentum solve: every quadrature point (and wall probe) steps
  /// its material with the velocity gradient of `field` at that point (the same local-basis
  /// L_eff as step(), fem/README.md) and commits. The FE velocity is set to the interpolant
  /// of field (for profiles and fields); the wall torque comes from the probes, the reaction
  /// torque is NaN (the prescribed field is not in equilibrium).
  const StepReport& step_prescribed(const VelocityField& field);
  /// Writes mesh, velocity and every committed quadrature-point state to PREFIX, PREFIX.info,
  /// PREFIX_fixed.data and PREFIX_variable.data (p::d::Triangulation::save with attached cell
  /// data; exact doubles) and returns the scalars. Collective.
  CellCheckpoint save(const std::string& prefix);
  bool finished() const;
  double time() const;
  /// Steps taken since the start of the run (restarts included).
  std::uint64_t steps_taken() const;
  const StepReport& last() const;
  /// Switches the outer wall (rigid co-rotation with the inner cylinder needs an angular
  /// velocity schedule).
  void set_outer_wall(OuterWall w);

  /// Fields at `points` radii r_k = R_i + (k + 1/2)(R_o - R_i)/points on the line z; the same
  /// result on every rank. Collective.
  std::vector<ProfilePoint> radial_profile(double z, unsigned points) const;
  /// Shear-band width on the FE field along the line z: the distance from the inner wall to
  /// the first radius where |gamma_h| = |r d(u_h/r)/dr| falls below fraction * max |gamma_h|
  /// after having reached it, the maximum and the crossing found on the finite-element
  /// function itself (sampled per cell, then golden-section / bisection to round-off), not on
  /// sampled profile points; the gap if it never falls below. Collective, same on every rank.
  double shear_band_width(double z, double fraction) const;
  /// L2 errors against an exact velocity u(r, z) and shear rate gamma(r, z). Collective.
  FieldErrors errors(const std::function<double(double, double)>& velocity,
                     const std::function<double(double, double)>& shear_rate) const;
  /// Calls f(r, z, committed stress) at every locally owned quadrature point.
  void for_each_local_stress(const std::function<void(double, double, const Mat3&)>& f) const;
  /// Writes directory/basename_NNNN.{vtu,pvtu} and rewrites directory/basename.pvd with all
  /// fields written so far. Collective; returns the .pvtu name.
  std::string write_fields(const std::string& directory, const std::string& basename);

  /// Collective.
  StateMemory state_memory() const;
  std::uint64_t n_dofs() const;
  std::uint64_t n_active_cells() const;

private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Shear-band width of sampled profile points: distance from the inner wall to where |gamma|
/// first falls below fraction * max |gamma| over the points (linear interpolation between
/// them), the gap if it never does. CouetteCell::shear_band_width works on the FE field.
double shear_band_width(const std::vector<ProfilePoint>& profile, double fraction,
                        double inner_radius, double outer_radius);

} // namespace enduring::fem
