#include "fem/couette_cell.hpp"

#include "common/units.hpp"

#include <deal.II/base/quadrature_lib.h>
#include <deal.II/base/quadrature_point_data.h>
#include <deal.II/base/utilities.h>
#include <deal.II/distributed/tria.h>
#include <deal.II/dofs/dof_handler.h>
#include <deal.II/dofs/dof_tools.h>
#include <deal.II/fe/fe_dgq.h>
#include <deal.II/fe/fe_q.h>
#include <deal.II/fe/fe_tools.h>
#include <deal.II/fe/fe_values.h>
#include <deal.II/grid/grid_generator.h>
#include <deal.II/lac/affine_constraints.h>
#include <deal.II/lac/dynamic_sparsity_pattern.h>
#include <deal.II/lac/full_matrix.h>
#include <deal.II/lac/petsc_precondition.h>
#include <deal.II/lac/petsc_solver.h>
#include <deal.II/lac/petsc_sparse_matrix.h>
#include <deal.II/lac/petsc_vector.h>
#include <deal.II/lac/solver_control.h>
#include <deal.II/lac/sparsity_tools.h>
#include <deal.II/numerics/data_out.h>
#include <deal.II/numerics/vector_tools.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <fstream>
#include <functional>
#include <limits>
#include <stdexcept>
#include <time.h>

namespace enduring::fem {

using namespace dealii;

namespace {

// Boundary ids of the colorized rectangle (r, z).
constexpr types::boundary_id inner_wall = 0, outer_wall = 1, bottom_wall = 2;

// Component (row or column) index of the 9x9 tangent for the local basis (r, theta, z) =
// (0, 1, 2).
constexpr int rt = 3 * 0 + 1, tr = 3 * 1 + 0, tz = 3 * 1 + 2;
// The tangent columns the cell uses: d sigma / d L_theta_r and d sigma / d L_theta_z.
constexpr TangentColumns couette_columns = (1u << tr) | (1u << tz);

struct PointData {
  std::unique_ptr<MaterialState> state;
};

using CellIt = Triangulation<2>::cell_iterator;

// CPU seconds of the calling thread (the phases of StepReport::cpu).
double cpu_seconds() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

// The velocity gradient the material sees (fem/README.md): in the co-rotating local basis
// (e_r, e_theta, e_z) only L_theta_r = r d(u/r)/dr and L_theta_z = du/dz are non-zero.
Mat3 local_velocity_gradient(double u, const Tensor<1, 2>& grad, double r) {
  Mat3 L = Mat3::Zero();
  L(1, 0) = grad[0] - u / r;
  L(1, 2) = grad[1];
  return L;
}

} // namespace

struct CouetteCell::Impl {
  MPI_Comm comm;
  CellParameters p;
  std::shared_ptr<const Material> material;
  parallel::distributed::Triangulation<2> tria;
  FE_Q<2> fe;
  FE_DGQ<2> fe_stress; // degree p-1: the local projection of quadrature-point stress
  DoFHandler<2> dof;
  QGauss<2> quad;
  QGauss<1> face_quad;
  IndexSet owned, relevant, wall_dofs;
  AffineConstraints<double> hanging, newton_constraints;
  PETScWrappers::MPI::SparseMatrix matrix;
  PETScWrappers::MPI::Vector u, u_old, rhs; // owned
  PETScWrappers::MPI::Vector u_ghost, u_old_ghost;
  std::unique_ptr<PETScWrappers::PreconditionBoomerAMG> amg; // solve()
  CellDataStorage<CellIt, PointData> states, wall_states;
  FullMatrix<double> stress_projection; // quadrature values -> DGQ(p-1) coefficients
  OuterWall outer;
  double t = 0.0, angle = 0.0, velocity_scale = 0.0;
  // The size of the forces in the last assembly: the l2 norm of the residual's terms summed
  // without cancellation (sum_q |f_q phi_i| w per cell and dof, squared and summed over the
  // cells). The linear solver's absolute tolerance is relative to it.
  double force_scale = 0.0;
  // The smallest d sigma_rtheta / d L_theta_r of the last tangent pass over this rank's
  // points and where it is (the failure messages report it: a negative one makes the
  // Jacobian indefinite).
  double min_tangent = 0.0, min_tangent_r = 0.0;
  double max_rate = 0.0; ///< max |L| over this rank's points in the last assembly
  std::uint64_t steps_taken = 0;
  StepReport report;
  std::vector<std::pair<double, std::string>> pvd_records;

  Impl(MPI_Comm c, const CellParameters& prm, std::shared_ptr<const Material> m)
      : comm(c), p(prm), material(std::move(m)), tria(c), fe(prm.degree), fe_stress(prm.degree - 1),
        dof(tria), quad(prm.degree + 1), face_quad(prm.degree + 1), outer(prm.outer) {
    make_coarse_mesh();
    refine_mesh();
    setup_system();
    setup_quadrature_point_history();
  }

  // Restart: the same coarse mesh, then p4est's refinement and partition from the files, then
  // the velocity and the point states from the attached cell data (pack_cell()).
  Impl(MPI_Comm c, const CellParameters& prm, std::shared_ptr<const Material> m,
       const std::string& prefix, const CellCheckpoint& k)
      : comm(c), p(prm), material(std::move(m)), tria(c), fe(prm.degree), fe_stress(prm.degree - 1),
        dof(tria), quad(prm.degree + 1), face_quad(prm.degree + 1), outer(prm.outer) {
    make_coarse_mesh();
    tria.load(prefix);
    setup_system();
    setup_quadrature_point_history();
    tria.notify_ready_to_unpack(
        k.attach_handle,
        [this](const CellIt& cell, const Triangulation<2>::CellStatus,
               const boost::iterator_range<std::vector<char>::const_iterator>& data) {
          unpack_cell(cell, data);
        });
    u.compress(VectorOperation::insert);
    t = k.time;
    angle = k.angle;
    velocity_scale = k.velocity_scale;
    steps_taken = k.steps;
    report = k.last;
    pvd_records = k.fields;
  }

  DoFHandler<2>::active_cell_iterator dof_cell(const CellIt& cell) const {
    return DoFHandler<2>::active_cell_iterator(&tria, cell->level(), cell->index(), &dof);
  }

  // One cell's checkpoint data as doubles: the cell's velocity dof values, the volume states,
  // the number of wall probes and their states (MaterialState::save()).
  std::vector<char> pack_cell(const CellIt& cell) const {
    std::vector<double> buffer;
    Vector<double> local(fe.n_dofs_per_cell());
    dof_cell(cell)->get_dof_values(u_ghost, local);
    buffer.assign(local.begin(), local.end());
    for (const auto& d : states.get_data(cell))
      d->state->save(buffer);
    const auto wall = wall_states.try_get_data(cell);
    buffer.push_back(wall ? static_cast<double>(wall->size()) : 0.0);
    if (wall)
      for (const auto& d : *wall)
        d->state->save(buffer);
    std::vector<char> bytes(buffer.size() * sizeof(double));
    std::memcpy(bytes.data(), buffer.data(), bytes.size());
    return bytes;
  }

  void unpack_cell(const CellIt& cell,
                   const boost::iterator_range<std::vector<char>::const_iterator>& data) {
    std::vector<double> buffer(static_cast<std::size_t>(data.size()) / sizeof(double));
    std::memcpy(buffer.data(), &*data.begin(), buffer.size() * sizeof(double));
    const double *in = buffer.data(), *end = in + buffer.size();
    const unsigned n = fe.n_dofs_per_cell();
    if (buffer.size() < n + 1)
      throw std::runtime_error("CouetteCell: checkpoint cell data too short");
    std::vector<types::global_dof_index> idx(n);
    dof_cell(cell)->get_dof_indices(idx);
    for (unsigned i = 0; i < n; ++i)
      if (owned.is_element(idx[i]))
        u(idx[i]) = in[i];
    in += n;
    for (auto& d : states.get_data(cell))
      in = d->state->restore(in, end);
    const auto wall = wall_states.try_get_data(cell);
    if (in == end || *in++ != static_cast<double>(wall ? wall->size() : 0))
      throw std::runtime_error("CouetteCell: checkpoint wall probes do not match the mesh");
    if (wall)
      for (auto& d : *wall)
        in = d->state->restore(in, end);
  }

  CellCheckpoint save(const std::string& prefix) {
    u_ghost = u;
    CellCheckpoint k;
    k.attach_handle = tria.register_data_attach(
        [this](const CellIt& cell, const Triangulation<2>::CellStatus) { return pack_cell(cell); },
        true);
    tria.save(prefix);
    k.time = t;
    k.angle = angle;
    k.velocity_scale = velocity_scale;
    k.steps = steps_taken;
    k.last = report;
    k.fields = pvd_records;
    return k;
  }

  bool torque_driven() const { return p.drive.quantity() == DrivenQuantity::torque; }

  void make_coarse_mesh() {
    const unsigned nr = p.radial_cells;
    std::vector<std::vector<double>> steps(2);
    const double q = nr > 1 ? std::pow(p.radial_grading, 1.0 / (nr - 1)) : 1.0;
    double sum = 0.0;
    for (unsigned k = 0; k < nr; ++k)
      sum += std::pow(q, k);
    // The graded coarse cells, each one in the subdivided zone split into equal parts.
    double r = p.inner_radius;
    for (unsigned k = 0; k < nr; ++k) {
      const double width = (p.outer_radius - p.inner_radius) * std::pow(q, k) / sum;
      const unsigned parts =
          p.subdivision_radius > 0.0 && !(r < p.subdivision_radius) ? 1 : p.radial_subdivisions;
      for (unsigned j = 0; j < parts; ++j)
        steps[0].push_back(width / parts);
      r += width;
    }
    steps[1].assign(p.axial_cells, p.height / p.axial_cells);
    GridGenerator::subdivided_hyper_rectangle(tria, steps, Point<2>(p.inner_radius, 0.0),
                                              Point<2>(p.outer_radius, p.height), true);
  }

  void refine_mesh() {
    tria.refine_global(p.global_refinements);
    for (unsigned k = 0; k < p.inner_wall_refinements; ++k) {
      for (const auto& cell : tria.active_cell_iterators())
        if (cell->is_locally_owned())
          for (const auto f : cell->face_indices())
            if (cell->face(f)->at_boundary() && cell->face(f)->boundary_id() == inner_wall)
              cell->set_refine_flag();
      tria.execute_coarsening_and_refinement();
    }
  }

  void setup_system() {
    dof.distribute_dofs(fe);
    owned = dof.locally_owned_dofs();
    DoFTools::extract_locally_relevant_dofs(dof, relevant);
    wall_dofs = DoFTools::extract_boundary_dofs(dof, ComponentMask(), {inner_wall});
    hanging.reinit(relevant);
    DoFTools::make_hanging_node_constraints(dof, hanging);
    hanging.close();
    newton_constraints.reinit(relevant);
    newton_constraints.merge(hanging);
    dirichlet(newton_constraints, 0.0); // the Newton update vanishes where values are given
    newton_constraints.close();

    DynamicSparsityPattern dsp(relevant);
    DoFTools::make_sparsity_pattern(dof, dsp, newton_constraints, false);
    SparsityTools::distribute_sparsity_pattern(dsp, owned, comm, relevant);
    matrix.reinit(owned, owned, dsp, comm);
    u.reinit(owned, comm);
    u_old.reinit(owned, comm);
    rhs.reinit(owned, comm);
    u_ghost.reinit(owned, relevant, comm);
    u_old_ghost.reinit(owned, relevant, comm);

    FETools::compute_projection_from_quadrature_points_matrix(fe_stress, quad, quad,
                                                              stress_projection);
  }

  // Dirichlet data for inner angular velocity omega (ignored if torque driven): inner wall
  // omega R_i, outer wall 0 or omega R_o, bottom 0 if no-slip. The inner wall comes first
  // so it owns the corner.
  void dirichlet(AffineConstraints<double>& c, double omega) const {
    if (!torque_driven())
      VectorTools::interpolate_boundary_values(
          dof, inner_wall, Functions::ConstantFunction<2>(omega * p.inner_radius), c);
    VectorTools::interpolate_boundary_values(
        dof, outer_wall,
        Functions::ConstantFunction<2>(outer == OuterWall::co_rotating ? omega * p.outer_radius
                                                                       : 0.0),
        c);
    if (p.bottom == BottomWall::no_slip)
      VectorTools::interpolate_boundary_values(dof, bottom_wall, Functions::ZeroFunction<2>(), c);
  }

  void setup_quadrature_point_history() {
    for (const auto& cell : tria.active_cell_iterators()) {
      if (!cell->is_locally_owned())
        continue;
      states.initialize(cell, quad.size());
      for (auto& d : states.get_data(cell))
        d->state = material->create_state();
      for (const auto f : cell->face_indices())
        if (cell->face(f)->at_boundary() && cell->face(f)->boundary_id() == inner_wall) {
          wall_states.initialize(cell, face_quad.size());
          for (auto& d : wall_states.get_data(cell))
            d->state = material->create_state();
        }
    }
  }

  // Assembles the residual R(u) of
  //   int rho (u - u_old)/dt v r + int [sigma_rtheta (dv/dr - v/r) + sigma_thetaz dv/dz] r
  //   - int_{inner wall} t_theta v r dz = 0
  // (per radian) into rhs = -R and, in a tangent pass (a Newton iteration), its Jacobian from
  // the consistent tangent, writing the trial state at every quadrature point; a residual pass
  // writes the trials without tangent and matrix (Newton's convergence check); a commit pass
  // (the converged velocity) advances and commits every point (Material::advance). Returns
  // the reaction sum_{wall dofs} R_i of the volume terms (the torque per radian over R_i).
  enum class Pass { tangent, residual, commit };
  double assemble_system(double dt, bool perturbed, double mean_torque, Pass pass,
                         const AffineConstraints<double>& constraints,
                         StepReport::CpuSeconds& cpu) {
    const bool with_matrix = pass == Pass::tangent;
    const double cpu_start = cpu_seconds();
    double cpu_material = 0.0;
    if (with_matrix) {
      matrix = 0;
      min_tangent = std::numeric_limits<double>::infinity();
    }
    rhs = 0;
    max_rate = 0.0;
    u_ghost = u;
    u_old_ghost = u_old;
    FEValues<2> fv(fe, quad,
                   update_values | update_gradients | update_quadrature_points | update_JxW_values);
    FEFaceValues<2> ffv(fe, face_quad,
                        update_values | update_quadrature_points | update_JxW_values);
    const unsigned n = fe.n_dofs_per_cell(), nq = quad.size();
    FullMatrix<double> Ke(n, n);
    Vector<double> Re(n);
    std::vector<types::global_dof_index> idx(n);
    std::vector<double> uq(nq), uoldq(nq);
    std::vector<Tensor<1, 2>> gq(nq);
    std::vector<double> B0(n), B1(n);
    std::vector<double> s_rt(nq), s_tz(nq), c00(nq), c01(nq), c10(nq), c11(nq);
    const double traction =
        mean_torque / (2.0 * units::pi * p.inner_radius * p.inner_radius * p.height);
    double reaction = 0.0, force_squares = 0.0;
    Vector<double> Fe(n); // |terms| of Re
    for (const auto& cell : dof.active_cell_iterators()) {
      if (!cell->is_locally_owned())
        continue;
      fv.reinit(cell);
      fv.get_function_values(u_ghost, uq);
      fv.get_function_gradients(u_ghost, gq);
      fv.get_function_values(u_old_ghost, uoldq);
      const auto data = states.get_data(cell);
      // The material at the cell's points (timed apart from the assembly).
      const double cpu_cell = cpu_seconds();
      for (unsigned q = 0; q < nq; ++q) {
        const Mat3 L = local_velocity_gradient(uq[q], gq[q], fv.quadrature_point(q)[0]);
        max_rate = std::max(max_rate, L.norm());
        if (with_matrix) {
          const MaterialResponse m =
              material->step(*data[q]->state, L, dt, perturbed, couette_columns);
          s_rt[q] = m.stress(0, 1);
          s_tz[q] = m.stress(1, 2);
          c00[q] = m.tangent(rt, tr);
          c01[q] = m.tangent(rt, tz);
          c10[q] = m.tangent(tz, tr);
          c11[q] = m.tangent(tz, tz);
          if (!(c00[q] >= min_tangent)) {
            min_tangent = c00[q];
            min_tangent_r = fv.quadrature_point(q)[0];
          }
        } else if (pass == Pass::residual) {
          const MaterialResponse m = material->step(*data[q]->state, L, dt, perturbed, 0);
          s_rt[q] = m.stress(0, 1);
          s_tz[q] = m.stress(1, 2);
        } else {
          const Mat3 stress = material->advance(*data[q]->state, L, dt, perturbed);
          s_rt[q] = stress(0, 1);
          s_tz[q] = stress(1, 2);
        }
      }
      cpu_material += cpu_seconds() - cpu_cell;
      Ke = 0;
      Re = 0;
      Fe = 0;
      for (unsigned q = 0; q < nq; ++q) {
        const double r = fv.quadrature_point(q)[0], w = fv.JxW(q) * r;
        const double inertia = p.density * (uq[q] - uoldq[q]) / dt;
        for (unsigned i = 0; i < n; ++i) {
          B0[i] = fv.shape_grad(i, q)[0] - fv.shape_value(i, q) / r;
          B1[i] = fv.shape_grad(i, q)[1];
        }
        for (unsigned i = 0; i < n; ++i) {
          Re(i) += (inertia * fv.shape_value(i, q) + s_rt[q] * B0[i] + s_tz[q] * B1[i]) * w;
          Fe(i) += (std::abs(inertia * fv.shape_value(i, q)) + std::abs(s_rt[q] * B0[i]) +
                    std::abs(s_tz[q] * B1[i])) *
                   w;
          if (with_matrix)
            for (unsigned j = 0; j < n; ++j)
              Ke(i, j) += (p.density / dt * fv.shape_value(i, q) * fv.shape_value(j, q) +
                           B0[i] * (c00[q] * B0[j] + c01[q] * B1[j]) +
                           B1[i] * (c10[q] * B0[j] + c11[q] * B1[j])) *
                          w;
        }
      }
      cell->get_dof_indices(idx);
      for (unsigned i = 0; i < n; ++i)
        if (wall_dofs.is_element(idx[i]))
          reaction += Re(i);
      if (torque_driven())
        for (const auto f : cell->face_indices())
          if (cell->face(f)->at_boundary() && cell->face(f)->boundary_id() == inner_wall) {
            ffv.reinit(cell, f);
            for (unsigned q = 0; q < face_quad.size(); ++q)
              for (unsigned i = 0; i < n; ++i) {
                const double f = traction * ffv.shape_value(i, q) * p.inner_radius * ffv.JxW(q);
                Re(i) -= f;
                Fe(i) += std::abs(f);
              }
          }
      for (unsigned i = 0; i < n; ++i)
        if (!constraints.is_constrained(idx[i]))
          force_squares += Fe(i) * Fe(i);
      Re *= -1.0; // the Newton system K du = -R
      if (with_matrix)
        constraints.distribute_local_to_global(Ke, Re, idx, matrix, rhs);
      else
        constraints.distribute_local_to_global(Re, idx, rhs);
    }
    if (with_matrix)
      matrix.compress(VectorOperation::add);
    rhs.compress(VectorOperation::add);
    const double sum = Utilities::MPI::sum(reaction, comm);
    force_scale = std::sqrt(Utilities::MPI::sum(force_squares, comm));
    cpu.material += cpu_material;
    cpu.assembly += cpu_seconds() - cpu_start - cpu_material;
    return sum;
  }

  // Solves matrix du = rhs (= -R) with the constraints the system was assembled with; returns
  // the iteration count. The AMG hierarchy is built from the first Newton matrix of a step
  // (new_step) and preconditions the step's later Newton systems too: the tangent changes
  // little within a step, GMRES still converges to the tolerance on the true residual, and the
  // setup (0.26 of 0.6 CPU seconds per Newton solve at 131841 dofs with the law when it was
  // rebuilt every time) is paid once per step. Rebuilt every step, so a restart reproduces
  // the solver path exactly.
  unsigned solve(PETScWrappers::MPI::Vector& du, const AffineConstraints<double>& constraints,
                 bool new_step, StepReport& report) {
    StepReport::CpuSeconds& cpu = report.cpu;
    du = 0;
    const double b = rhs.l2_norm();
    const double tolerance = p.linear_tolerance * std::max(b, force_scale);
    if (new_step)
      amg.reset();
    if (b <= tolerance) // already converged: no AMG, no Krylov
      return 0;
    // The tolerance on the true residual (GMRES is right-preconditioned, so PETSc monitors
    // |b - K du|, not the preconditioned residual): relative to the right-hand side, but not
    // below linear_tolerance times the forces. Near Newton's convergence |b| is many orders
    // below the forces, and a reduction relative to it alone would chase round-off: the
    // attainable relative residual is ~ eps cond(K), ~1e-10 at 1e5 dofs on graded meshes
    // (GMRES then stalled at its restart length).
    SolverControl control(10000, tolerance);
    const double cpu_start = cpu_seconds();
    if (!amg) {
      PETScWrappers::PreconditionBoomerAMG::AdditionalData amg_data;
      amg_data.symmetric_operator = p.linear_solver == LinearSolver::cg;
      amg = std::make_unique<PETScWrappers::PreconditionBoomerAMG>(matrix, amg_data);
    }
    const double cpu_amg = cpu_seconds();
    cpu.amg_setup += cpu_amg - cpu_start;
    try {
      if (p.linear_solver == LinearSolver::cg) {
        PETScWrappers::SolverCG cg(control, comm);
        cg.solve(matrix, du, rhs, *amg);
      } else {
        PETScWrappers::SolverGMRES gmres(control, comm,
                                         PETScWrappers::SolverGMRES::AdditionalData(100, true));
        gmres.solve(matrix, du, rhs, *amg);
      }
    } catch (const SolverControl::NoConvergence&) {
      // The fallback (fem/README.md, "Robust solve"): MUMPS' LU, which does not care whether
      // the tangent is definite, for systems up to direct_solver_max_dofs; otherwise the
      // failure goes to step(), which cuts the time step.
      cpu.krylov += cpu_seconds() - cpu_amg;
      if (dof.n_dofs() > p.direct_solver_max_dofs)
        throw;
      const double cpu_direct = cpu_seconds();
      du = 0;
      SolverControl direct_control(1, 0.0);
      PETScWrappers::SparseDirectMUMPS mumps(direct_control, comm);
      mumps.solve(matrix, du, rhs);
      ++report.direct_solves;
      // LU of a nearly singular system: accept it only if the true residual passes the
      // same test as the Krylov solve (up to a factor 1e3 for the LU's round-off).
      PETScWrappers::MPI::Vector residual(owned, comm);
      matrix.vmult(residual, du);
      residual -= rhs;
      const double res = residual.l2_norm();
      cpu.krylov += cpu_seconds() - cpu_direct;
      if (!(res <= 1e3 * tolerance))
        throw SolverControl::NoConvergence(1, res);
      constraints.distribute(du);
      return control.last_step();
    }
    cpu.krylov += cpu_seconds() - cpu_amg;
    constraints.distribute(du);
    return control.last_step();
  }

  // The law at the inner-wall face quadrature points for the converged velocity: the wall
  // torque -2 pi R_i^2 int sigma_rtheta dz and the mean wall velocity. Advances (commits) the
  // wall probes.
  std::pair<double, double> wall_torque_and_velocity(double dt, bool perturbed,
                                                     StepReport::CpuSeconds& cpu) {
    FEFaceValues<2> ffv(fe, face_quad,
                        update_values | update_gradients | update_quadrature_points |
                            update_JxW_values);
    std::vector<double> uq(face_quad.size());
    std::vector<Tensor<1, 2>> gq(face_quad.size());
    double integral = 0.0, velocity = 0.0;
    for (const auto& cell : dof.active_cell_iterators()) {
      if (!cell->is_locally_owned())
        continue;
      for (const auto f : cell->face_indices()) {
        if (!cell->face(f)->at_boundary() || cell->face(f)->boundary_id() != inner_wall)
          continue;
        ffv.reinit(cell, f);
        ffv.get_function_values(u_ghost, uq);
        ffv.get_function_gradients(u_ghost, gq);
        const auto data = wall_states.get_data(cell);
        for (unsigned q = 0; q < face_quad.size(); ++q) {
          const double r = ffv.quadrature_point(q)[0];
          const double cpu_point = cpu_seconds();
          const Mat3 stress = material->advance(
              *data[q]->state, local_velocity_gradient(uq[q], gq[q], r), dt, perturbed);
          cpu.material += cpu_seconds() - cpu_point;
          integral += stress(0, 1) * ffv.JxW(q);
          velocity += uq[q] * ffv.JxW(q);
        }
      }
    }
    integral = Utilities::MPI::sum(integral, comm);
    velocity = Utilities::MPI::sum(velocity, comm) / p.height;
    return {-2.0 * units::pi * p.inner_radius * p.inner_radius * integral, velocity};
  }

  template <typename F> void for_each_state(F&& f) {
    for (const auto& cell : tria.active_cell_iterators()) {
      if (!cell->is_locally_owned())
        continue;
      for (auto& d : states.get_data(cell))
        f(*d->state);
      if (auto w = wall_states.try_get_data(cell))
        for (auto& d : *w)
          f(*d->state);
    }
  }

  struct StepTiming {
    double t_next, dt, mean_drive;
    bool perturbed;
  };

  StepTiming next_step() const {
    const double t_end = p.drive.end_time();
    if (t >= t_end)
      throw std::logic_error("CouetteCell::step: the schedule has ended");
    // Step n ends at (n + 1) dt, the last one on the end (a remainder below 1e-9 dt is merged
    // into it): schedule switches on multiples of dt stay exact, and every regular step has
    // exactly the input dt (laws whose cohort bookkeeping depends on dt see the same one).
    const bool last = t_end - t < p.time_step * (1.0 + 1e-9);
    const double t_next = last ? t_end : (steps_taken + 1) * p.time_step;
    const double dt = last ? t_end - t : p.time_step;
    // The step's drive is the schedule's exact mean over the step: for an angular velocity,
    // the inner cylinder turns by exactly the scheduled angle.
    const double mean_drive = (p.drive.integral(t_next) - p.drive.integral(t)) / dt;
    return {t_next, dt, mean_drive, p.drive.at(0.5 * (t + t_next)).perturbed};
  }

  // The constraints of the first Newton update of a step, the predictor: the update carries
  // the change of the wall velocities, du = u_D(omega) - u_old on the Dirichlet walls, and the
  // tangent at the previous step's velocity spreads it over the gap. Setting the new wall
  // values on u_old instead would put the whole change into the first cell layer, a shear rate
  // ~ Omega R_i / h there: on fine meshes gamma dt = O(1), where the Jaumann update turns the
  // stress away and d sigma / d gamma < 0, and the indefinite Jacobian makes AMG-GMRES diverge
  // (the Maxwell material at 131841 dofs did). Needs u_old_ghost.
  AffineConstraints<double> predictor_constraints(double omega) const {
    AffineConstraints<double> values(relevant);
    values.merge(hanging);
    dirichlet(values, omega);
    values.close();
    // u = sum_j a_ij u_j + g_i with u_old satisfying the same relations up to its own g:
    // du_i = sum_j a_ij du_j + g_i - u_old_i + sum_j a_ij u_old_j.
    AffineConstraints<double> c(relevant);
    for (const auto& line : values.get_lines()) {
      c.add_line(line.index);
      double g = line.inhomogeneity - u_old_ghost(line.index);
      for (const auto& [j, a] : line.entries) {
        c.add_entry(line.index, j, a);
        g += a * u_old_ghost(j);
      }
      c.set_inhomogeneity(line.index, g);
    }
    c.close();
    return c;
  }

  // A failed attempt of a sub-step: states reverted, u = u_old; step() cuts the sub-step.
  struct StepFailure : std::runtime_error {
    using std::runtime_error::runtime_error;
  };
  // The smallest tangent d sigma_rtheta / d L_theta_r over all ranks and its radius, for the
  // failure messages. Collective.
  std::string tangent_diagnostic() const {
    struct {
      double value;
      int rank;
    } local{min_tangent, static_cast<int>(Utilities::MPI::this_mpi_process(comm))}, global{};
    MPI_Allreduce(&local, &global, 1, MPI_DOUBLE_INT, MPI_MINLOC, comm);
    double r = min_tangent_r;
    MPI_Bcast(&r, 1, MPI_DOUBLE, global.rank, comm);
    return "; smallest d sigma_rtheta / d L_theta_r " + std::to_string(global.value) +
           " at r = " + std::to_string(r);
  }

  double velocity_scale_committed = 0.0; // velocity_scale at the start of the sub-step
  void revert_attempt() {
    for_each_state([](MaterialState& s) { s.revert(); });
    u = u_old;
    velocity_scale = velocity_scale_committed;
  }

  // One step on the grid: [t, t_next] of next_step(), as one sub-step or, if that fails, as
  // sub-steps of half the length (fem/README.md, "Robust solve"), each retried from the
  // committed state, regrowing by 2 after each converged one. Every sub-step's drive is the
  // schedule's exact mean over it, so the angle stays exact. The cut length is not carried to
  // the next step: a restart reproduces the solver path.
  const StepReport& step() {
    const StepTiming timing = next_step();
    const double t_end = timing.t_next, full = timing.dt;
    StepReport r;
    r.substeps = 0;
    const double cpu_start = cpu_seconds();
    const double angle_start = angle;
    double h = full, angular_velocity = 0.0;
    while (t < t_end) {
      const bool last = t_end - t < h * (1.0 + 1e-9);
      const double t1 = last ? t_end : t + h;
      try {
        angular_velocity = substep(t1, r);
        ++r.substeps;
        r.min_substep = r.substeps == 1 ? t1 - r.time : std::min(r.min_substep, t1 - r.time);
        h = std::min(2.0 * h, full);
      } catch (const StepFailure& e) {
        ++r.failed_attempts;
        if (!(p.min_time_step > 0.0) || 0.5 * (t1 - t) < p.min_time_step * (1.0 - 1e-9))
          throw std::runtime_error(std::string(e.what()) +
                                   (p.min_time_step > 0.0
                                        ? "; sub-step " + std::to_string(t1 - t) +
                                              " cannot be halved above Solver/Minimum time "
                                              "step = " +
                                              std::to_string(p.min_time_step)
                                        : std::string()));
        h = 0.5 * (t1 - t);
      }
    }
    ++steps_taken;
    r.time = t;
    r.angle = angle;
    // One sub-step: its value as it is (the angle was advanced by it times dt).
    r.angular_velocity = r.substeps == 1 ? angular_velocity : (angle - angle_start) / full;
    r.cpu.total = cpu_seconds() - cpu_start;
    r.local_points = local_points();
    report = r;
    return report;
  }

  // Backward Euler over [t, t1] with Newton's method; commits and advances t and angle, or
  // throws StepFailure with the cell as it was. Adds the iterations and timings to r, sets
  // the torques and r.time (the sub-step's start, for step()); returns the sub-step's mean
  // angular velocity.
  double substep(const double t1, StepReport& r) {
    const double dt = t1 - t;
    const double mean_drive = (p.drive.integral(t1) - p.drive.integral(t)) / dt;
    const bool perturbed = p.drive.at(0.5 * (t + t1)).perturbed;
    const double omega = torque_driven() ? 0.0 : mean_drive;
    r.time = t;

    u_old = u;
    u_old_ghost = u_old;
    velocity_scale_committed = velocity_scale;
    const AffineConstraints<double> predictor = predictor_constraints(omega);

    unsigned iterations = 0;
    bool converged = false;
    double change = 0.0, previous_change = 0.0; // |du| of the last two Newton updates
    // The line search: the residual norm where the last corrector update du started (u_start)
    // and its Armijo test at the new iterate; < 0 after the predictor (other constraints).
    double residual_start = -1.0;
    PETScWrappers::MPI::Vector u_start(owned, comm), du(owned, comm);
    while (!converged) {
      if (iterations == p.max_newton_iterations) {
        revert_attempt();
        throw StepFailure("Newton did not converge in " + std::to_string(p.max_newton_iterations) +
                          " iterations at t = " + std::to_string(t) + " (dt " + std::to_string(dt) +
                          ")");
      }
      // Newton's last iteration mostly finds the residual below the linear tolerance (then du
      // = 0, solve()). When the quadratic model |du_k|^2 / |du_(k-1)| predicts an update below
      // the Newton tolerance, that residual is checked first without the tangent (one law
      // update per point instead of one per tangent column plus one): the same test and the
      // same result as the full iteration, at a third of the law's cost when it passes.
      if (iterations >= 2 &&
          change * change <= p.newton_tolerance * velocity_scale * previous_change) {
        assemble_system(dt, perturbed, mean_drive, Pass::residual, newton_constraints, r.cpu);
        if (rhs.l2_norm() <= p.linear_tolerance * force_scale) {
          ++iterations;
          ++r.newton_iterations;
          break;
        }
      }
      const AffineConstraints<double>& constraints =
          iterations == 0 ? predictor : newton_constraints;
      assemble_system(dt, perturbed, mean_drive, Pass::tangent, constraints, r.cpu);
      double residual = rhs.l2_norm();
      // Armijo on the residual norm: |R(u_start + a du)| <= (1 - 1e-4 a) |R(u_start)|, a =
      // 1, 1/2, ..., 1/256. The full update's test is free (this assembly); a shortened one
      // costs a residual pass per trial and the tangent pass at the accepted point. Near
      // convergence (|R| within 1e3 linear tolerances of the forces) round-off decides the
      // norm and the update is taken as it is.
      if (p.line_search && residual_start >= 0.0 && !(residual <= (1.0 - 1e-4) * residual_start) &&
          !(residual <= 1e3 * p.linear_tolerance * force_scale)) {
        const double full_residual = residual;
        double alpha = 1.0;
        bool accepted = false;
        while (!accepted && alpha > 1.0 / 256.0 * (1.0 + 1e-9)) {
          alpha *= 0.5;
          u = u_start;
          u.add(alpha, du);
          assemble_system(dt, perturbed, mean_drive, Pass::residual, newton_constraints, r.cpu);
          residual = rhs.l2_norm();
          accepted = residual <= (1.0 - 1e-4 * alpha) * residual_start;
        }
        if (!accepted) {
          revert_attempt();
          throw StepFailure("the Newton line search found no decrease of the residual in "
                            "iteration " +
                            std::to_string(iterations) + " at t = " + std::to_string(t) + " (dt " +
                            std::to_string(dt) + ", |R| " + std::to_string(residual_start) +
                            " -> " + std::to_string(full_residual) + " at the full update)" +
                            tangent_diagnostic());
        }
        ++r.line_search_cuts;
        change *= alpha;
        assemble_system(dt, perturbed, mean_drive, Pass::tangent, constraints, r.cpu);
      }
      const auto t0 = std::chrono::steady_clock::now();
      try {
        r.linear_iterations += solve(du, constraints, iterations == 0, r);
      } catch (const SolverControl::NoConvergence& e) { // a failed step leaves the cell as it was
        revert_attempt();
        throw StepFailure("the linear solver did not converge in Newton iteration " +
                          std::to_string(iterations + 1) + " at t = " + std::to_string(t) +
                          " (dt " + std::to_string(dt) + ", " + std::to_string(e.last_step) +
                          " iterations, residual " + std::to_string(e.last_residual) + ")" +
                          tangent_diagnostic());
      }
      r.linear_seconds +=
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      residual_start = iterations == 0 ? -1.0 : residual;
      u_start = u;
      u += du;
      ++iterations;
      ++r.newton_iterations;
      velocity_scale = std::max(velocity_scale, u.l2_norm());
      previous_change = change;
      change = du.l2_norm();
      if (!std::isfinite(change)) {
        revert_attempt();
        throw StepFailure("Newton's update is not finite in iteration " +
                          std::to_string(iterations) + " at t = " + std::to_string(t));
      }
      converged = change == 0.0 || change <= p.newton_tolerance * velocity_scale;
    }
    if (p.max_strain_increment > 0.0) {
      // The rate of the last assembly (at the converged velocity up to the last small update).
      const double rate = Utilities::MPI::max(max_rate, comm);
      if (rate * dt > p.max_strain_increment) {
        revert_attempt();
        throw StepFailure("the strain increment " + std::to_string(rate * dt) +
                          " at t = " + std::to_string(t) + " (dt " + std::to_string(dt) +
                          ") is above Solver/Maximum strain increment = " +
                          std::to_string(p.max_strain_increment));
      }
    }
    // The law at the converged velocity, committed in place (Material::advance): the points
    // with the reaction, then the wall probes.
    const double reaction =
        assemble_system(dt, perturbed, mean_drive, Pass::commit, newton_constraints, r.cpu);
    r.torque_reaction = 2.0 * units::pi * p.inner_radius * reaction;
    const auto [torque_wall, wall_velocity] = wall_torque_and_velocity(dt, perturbed, r.cpu);
    r.torque_wall = torque_wall;
    const double angular_velocity = torque_driven() ? wall_velocity / p.inner_radius : omega;
    angle += angular_velocity * dt;
    t = t1;
    return angular_velocity;
  }

  std::uint64_t local_points() const {
    std::uint64_t n = 0;
    for (const auto& cell : tria.active_cell_iterators())
      if (cell->is_locally_owned()) {
        n += states.get_data(cell).size();
        if (const auto w = wall_states.try_get_data(cell))
          n += w->size();
      }
    return n;
  }

  const StepReport& step_prescribed(const VelocityField& field) {
    const StepTiming timing = next_step();
    const double t0 = t, t1 = timing.t_next, dt = timing.dt;
    const bool perturbed = timing.perturbed;
    const auto law_at = [&](MaterialState& state, const Point<2>& x) {
      const PrescribedVelocity v = field(x[0], x[1], t0, t1);
      Tensor<1, 2> grad;
      grad[0] = v.du_dr;
      grad[1] = v.du_dz;
      return material->advance(state, local_velocity_gradient(v.u, grad, x[0]), dt, perturbed);
    };
    FEValues<2> fv(fe, quad, update_quadrature_points);
    FEFaceValues<2> ffv(fe, face_quad, update_quadrature_points | update_JxW_values);
    double integral = 0.0, velocity = 0.0;
    for (const auto& cell : dof.active_cell_iterators()) {
      if (!cell->is_locally_owned())
        continue;
      fv.reinit(cell);
      const auto data = states.get_data(cell);
      for (unsigned q = 0; q < quad.size(); ++q)
        law_at(*data[q]->state, fv.quadrature_point(q));
      for (const auto f : cell->face_indices())
        if (cell->face(f)->at_boundary() && cell->face(f)->boundary_id() == inner_wall) {
          ffv.reinit(cell, f);
          const auto wall = wall_states.get_data(cell);
          for (unsigned q = 0; q < face_quad.size(); ++q) {
            const Point<2>& x = ffv.quadrature_point(q);
            integral += law_at(*wall[q]->state, x)(0, 1) * ffv.JxW(q);
            velocity += field(x[0], x[1], t0, t1).u * ffv.JxW(q);
          }
        }
    }
    struct Interpolant : Function<2> {
      const VelocityField& f;
      double a, b;
      Interpolant(const VelocityField& g, double t0_, double t1_) : f(g), a(t0_), b(t1_) {}
      double value(const Point<2>& x, unsigned) const override { return f(x[0], x[1], a, b).u; }
    };
    VectorTools::interpolate(dof, Interpolant(field, t0, t1), u);
    hanging.distribute(u);
    StepReport r;
    r.torque_wall =
        -2.0 * units::pi * p.inner_radius * p.inner_radius * Utilities::MPI::sum(integral, comm);
    r.torque_reaction = std::numeric_limits<double>::quiet_NaN();
    r.angular_velocity = Utilities::MPI::sum(velocity, comm) / p.height / p.inner_radius;
    angle += r.angular_velocity * dt;
    t = t1;
    ++steps_taken;
    r.time = t;
    r.angle = angle;
    report = r;
    return report;
  }

  StateMemory state_memory() const {
    StateMemory m;
    for (const auto& cell : tria.active_cell_iterators()) {
      if (!cell->is_locally_owned())
        continue;
      for (const auto& d : states.get_data(cell)) {
        ++m.points;
        m.bytes += d->state->bytes();
      }
      if (const auto w = wall_states.try_get_data(cell))
        for (const auto& d : *w) {
          ++m.points;
          m.bytes += d->state->bytes();
        }
    }
    m.points = Utilities::MPI::sum(m.points, comm);
    m.bytes = Utilities::MPI::sum(m.bytes, comm);
    return m;
  }

  // Point location with half-open cells (x^ in (0, 1], except at the domain's start), so
  // every point belongs to exactly one cell whatever the partition.
  static bool unit_point_in(double v, bool at_start) {
    const double eps = 1e-12;
    return v <= 1.0 + eps && (v > eps || (at_start && v >= -eps));
  }

  double profile_radius(unsigned k, unsigned points) const {
    return p.inner_radius + (k + 0.5) * (p.outer_radius - p.inner_radius) / points;
  }

  std::vector<ProfilePoint> radial_profile(double z, unsigned points) const {
    constexpr unsigned nv = 7; // u, gamma, sigma_rt, sigma_tz, sigma_rr, sigma_tt, sigma_zz
    std::vector<double> values(points * nv, 0.0);
    const unsigned n = fe.n_dofs_per_cell(), nq = quad.size();
    std::vector<types::global_dof_index> idx(n);
    PETScWrappers::MPI::Vector ghost(owned, relevant, comm);
    ghost = u;
    for (unsigned k = 0; k < points; ++k) {
      const double r = profile_radius(k, points);
      for (const auto& cell : dof.active_cell_iterators()) {
        if (!cell->is_locally_owned())
          continue;
        const Point<2> lo = cell->vertex(0), hi = cell->vertex(3);
        const Point<2> x((r - lo[0]) / (hi[0] - lo[0]), (z - lo[1]) / (hi[1] - lo[1]));
        if (!unit_point_in(x[0], false) || !unit_point_in(x[1], lo[1] <= 0.0))
          continue;
        cell->get_dof_indices(idx);
        double uval = 0.0;
        Tensor<1, 2> grad;
        for (unsigned i = 0; i < n; ++i) {
          Tensor<1, 2> g = fe.shape_grad(i, x);
          g[0] /= hi[0] - lo[0];
          g[1] /= hi[1] - lo[1];
          const double ui = ghost(idx[i]);
          uval += ui * fe.shape_value(i, x);
          grad += ui * g;
        }
        const auto data = states.get_data(cell);
        Mat3 sigma = Mat3::Zero();
        for (unsigned i = 0; i < fe_stress.n_dofs_per_cell(); ++i) {
          Mat3 coefficient = Mat3::Zero();
          for (unsigned q = 0; q < nq; ++q)
            coefficient += stress_projection(i, q) * data[q]->state->stress();
          sigma += fe_stress.shape_value(i, x) * coefficient;
        }
        const double v[nv] = {uval,        local_velocity_gradient(uval, grad, r)(1, 0),
                              sigma(0, 1), sigma(1, 2),
                              sigma(0, 0), sigma(1, 1),
                              sigma(2, 2)};
        std::copy(v, v + nv, values.begin() + nv * k);
        break;
      }
    }
    Utilities::MPI::sum(values, comm, values);
    std::vector<ProfilePoint> out(points);
    for (unsigned k = 0; k < points; ++k) {
      const double* v = &values[nv * k];
      out[k] = {profile_radius(k, points), v[0], v[1], v[2], v[3], v[4], v[5], v[6]};
    }
    return out;
  }

  // The locally owned cells crossed by the line z (half-open in z, as radial_profile), in
  // radial order, with their velocity dof values: the FE shear rate at any radius of each.
  struct LineCell {
    double lo, hi, y; // radial extent, unit coordinate of the line
    Vector<double> values;
  };
  std::vector<LineCell> line_cells(double z) const {
    PETScWrappers::MPI::Vector ghost(owned, relevant, comm);
    ghost = u;
    std::vector<LineCell> cells;
    for (const auto& cell : dof.active_cell_iterators()) {
      if (!cell->is_locally_owned())
        continue;
      const Point<2> lo = cell->vertex(0), hi = cell->vertex(3);
      const double y = (z - lo[1]) / (hi[1] - lo[1]);
      if (!unit_point_in(y, lo[1] <= 0.0))
        continue;
      LineCell c{lo[0], hi[0], y, Vector<double>(fe.n_dofs_per_cell())};
      cell->get_dof_values(ghost, c.values);
      cells.push_back(std::move(c));
    }
    std::sort(cells.begin(), cells.end(),
              [](const LineCell& a, const LineCell& b) { return a.lo < b.lo; });
    return cells;
  }

  // gamma_h = r d(u_h/r)/dr of a line cell at radius r in [lo, hi].
  double shear_rate_at(const LineCell& c, double r) const {
    const Point<2> x((r - c.lo) / (c.hi - c.lo), c.y);
    double uval = 0.0, du = 0.0;
    for (unsigned i = 0; i < fe.n_dofs_per_cell(); ++i) {
      uval += c.values(i) * fe.shape_value(i, x);
      du += c.values(i) * fe.shape_grad(i, x)[0] / (c.hi - c.lo);
    }
    return du - uval / r;
  }

  // The band width of CouetteCell::shear_band_width. Each cell is sampled at 33 radii; the
  // maximum is polished by golden-section search between the neighbours of the best sample,
  // a crossing by bisection between the last sample before and the first after it (both to
  // round-off), so the width is a continuous function of the FE field and converges with it.
  double shear_band_width(double z, double fraction) const {
    const std::vector<LineCell> cells = line_cells(z);
    constexpr unsigned samples = 32;
    const auto rate = [&](const LineCell& c, double r) { return std::abs(shear_rate_at(c, r)); };
    double peak = 0.0;
    for (const auto& c : cells) {
      const double dr = (c.hi - c.lo) / samples;
      unsigned best = 0;
      double best_value = -1.0;
      for (unsigned k = 0; k <= samples; ++k) {
        const double v = rate(c, c.lo + k * dr);
        if (v > best_value) {
          best_value = v;
          best = k;
        }
      }
      double a = c.lo + (best > 0 ? best - 1 : 0) * dr;
      double b = c.lo + std::min(best + 1, samples) * dr;
      const double g = 0.5 * (std::sqrt(5.0) - 1.0);
      double x1 = b - g * (b - a), x2 = a + g * (b - a), f1 = rate(c, x1), f2 = rate(c, x2);
      for (int it = 0; it < 80 && b - a > 1e-14 * std::abs(b); ++it) {
        if (f1 < f2) {
          a = x1;
          x1 = x2;
          f1 = f2;
          x2 = a + g * (b - a);
          f2 = rate(c, x2);
        } else {
          b = x2;
          x2 = x1;
          f2 = f1;
          x1 = b - g * (b - a);
          f1 = rate(c, x1);
        }
      }
      peak = std::max({peak, best_value, f1, f2});
    }
    peak = Utilities::MPI::max(peak, comm);
    const double gap = p.outer_radius - p.inner_radius;
    if (!(peak > 0.0))
      return gap;
    const double threshold = fraction * peak;
    // The smallest radius >= from where holds(|gamma_h|) is true, over all ranks (inf: none).
    const auto first = [&](double from, const std::function<bool(double)>& holds) {
      double found = std::numeric_limits<double>::infinity();
      for (const auto& c : cells) {
        if (c.hi <= from)
          continue;
        if (c.lo >= found)
          break;
        const double a = std::max(c.lo, from);
        if (holds(rate(c, a))) {
          found = std::min(found, a);
          continue;
        }
        double before = a;
        for (unsigned k = 1; k <= samples; ++k) {
          const double r = a + k * (c.hi - a) / samples;
          if (holds(rate(c, r))) {
            double lo = before, hi = r;
            for (int it = 0; it < 100 && hi - lo > 1e-15 * hi; ++it) {
              const double mid = 0.5 * (lo + hi);
              (holds(rate(c, mid)) ? hi : lo) = mid;
            }
            found = std::min(found, hi);
            break;
          }
          before = r;
        }
      }
      return Utilities::MPI::min(found, comm);
    };
    const double reached = first(p.inner_radius, [&](double v) { return v >= threshold; });
    if (!std::isfinite(reached))
      return gap;
    const double edge = first(reached, [&](double v) { return v < threshold; });
    return std::isfinite(edge) ? edge - p.inner_radius : gap;
  }

  FieldErrors errors(const std::function<double(double, double)>& velocity,
                     const std::function<double(double, double)>& shear_rate) const {
    PETScWrappers::MPI::Vector ghost(owned, relevant, comm);
    ghost = u;
    const QGauss<2> q_err(p.degree + 2);
    FEValues<2> fv(fe, q_err,
                   update_values | update_gradients | update_quadrature_points | update_JxW_values);
    std::vector<double> uq(q_err.size());
    std::vector<Tensor<1, 2>> gq(q_err.size());
    double eu = 0.0, eg = 0.0;
    for (const auto& cell : dof.active_cell_iterators()) {
      if (!cell->is_locally_owned())
        continue;
      fv.reinit(cell);
      fv.get_function_values(ghost, uq);
      fv.get_function_gradients(ghost, gq);
      for (unsigned q = 0; q < q_err.size(); ++q) {
        const Point<2> x = fv.quadrature_point(q);
        const double w = fv.JxW(q) * x[0];
        const double du = uq[q] - velocity(x[0], x[1]);
        const double dg =
            local_velocity_gradient(uq[q], gq[q], x[0])(1, 0) - shear_rate(x[0], x[1]);
        eu += du * du * w;
        eg += dg * dg * w;
      }
    }
    return {std::sqrt(Utilities::MPI::sum(eu, comm)), std::sqrt(Utilities::MPI::sum(eg, comm))};
  }

  void for_each_local_stress(const std::function<void(double, double, const Mat3&)>& f) const {
    FEValues<2> fv(fe, quad, update_quadrature_points);
    for (const auto& cell : dof.active_cell_iterators()) {
      if (!cell->is_locally_owned())
        continue;
      fv.reinit(cell);
      const auto data = states.get_data(cell);
      for (unsigned q = 0; q < quad.size(); ++q)
        f(fv.quadrature_point(q)[0], fv.quadrature_point(q)[1], data[q]->state->stress());
    }
  }

  // u_theta as a nodal field; shear rate and stress components as cell averages over the
  // quadrature points; the partition.
  std::string write_fields(const std::string& directory, const std::string& basename) {
    PETScWrappers::MPI::Vector ghost(owned, relevant, comm);
    ghost = u;
    const std::vector<std::string> names = {"shear_rate", "stress_rtheta",     "stress_thetaz",
                                            "stress_rr",  "stress_thetatheta", "stress_zz",
                                            "subdomain"};
    std::vector<Vector<float>> cell_data(names.size(), Vector<float>(tria.n_active_cells()));
    FEValues<2> fv(fe, quad,
                   update_values | update_gradients | update_quadrature_points | update_JxW_values);
    std::vector<double> uq(quad.size());
    std::vector<Tensor<1, 2>> gq(quad.size());
    for (const auto& cell : dof.active_cell_iterators()) {
      if (!cell->is_locally_owned())
        continue;
      fv.reinit(cell);
      fv.get_function_values(ghost, uq);
      fv.get_function_gradients(ghost, gq);
      const auto data = states.get_data(cell);
      double area = 0.0, gamma = 0.0;
      Mat3 sigma = Mat3::Zero();
      for (unsigned q = 0; q < quad.size(); ++q) {
        const double r = fv.quadrature_point(q)[0];
        area += fv.JxW(q);
        gamma += local_velocity_gradient(uq[q], gq[q], r)(1, 0) * fv.JxW(q);
        sigma += data[q]->state->stress() * fv.JxW(q);
      }
      sigma /= area;
      const double v[] = {gamma / area,
                          sigma(0, 1),
                          sigma(1, 2),
                          sigma(0, 0),
                          sigma(1, 1),
                          sigma(2, 2),
                          double(tria.locally_owned_subdomain())};
      for (unsigned c = 0; c < names.size(); ++c)
        cell_data[c](cell->active_cell_index()) = static_cast<float>(v[c]);
    }
    DataOut<2> out;
    out.attach_dof_handler(dof);
    out.add_data_vector(ghost, "u_theta");
    for (unsigned c = 0; c < names.size(); ++c)
      out.add_data_vector(cell_data[c], names[c], DataOut<2>::type_cell_data);
    out.build_patches(p.degree);
    const std::string pvtu = out.write_vtu_with_pvtu_record(
        directory + "/", basename, static_cast<unsigned>(pvd_records.size()), comm, 4);
    pvd_records.emplace_back(t, pvtu);
    if (Utilities::MPI::this_mpi_process(comm) == 0) {
      std::ofstream pvd(directory + "/" + basename + ".pvd");
      DataOutBase::write_pvd_record(pvd, pvd_records);
    }
    return pvtu;
  }
};

} // namespace enduring::fem

namespace enduring::fem {

namespace {
const CellParameters& checked(const CellParameters& p) {
  if (p.outer == OuterWall::co_rotating && p.drive.quantity() == DrivenQuantity::torque)
    throw std::logic_error("CouetteCell: a co-rotating outer wall needs an angular velocity");
  if (p.degree < 1 || p.radial_cells < 1 || p.axial_cells < 1 || !(p.time_step > 0.0))
    throw std::logic_error("CouetteCell: degree, cell counts and time step must be positive");
  return p;
}
} // namespace

CouetteCell::CouetteCell(MPI_Comm comm, const CellParameters& p,
                         std::shared_ptr<const Material> material)
    : impl_(std::make_unique<Impl>(comm, checked(p), std::move(material))) {}
CouetteCell::CouetteCell(MPI_Comm comm, const CellParameters& p,
                         std::shared_ptr<const Material> material, const std::string& prefix,
                         const CellCheckpoint& scalars)
    : impl_(std::make_unique<Impl>(comm, checked(p), std::move(material), prefix, scalars)) {}
CouetteCell::~CouetteCell() = default;

const StepReport& CouetteCell::step() {
  return impl_->step();
}
const StepReport& CouetteCell::step_prescribed(const VelocityField& field) {
  return impl_->step_prescribed(field);
}
CellCheckpoint CouetteCell::save(const std::string& prefix) {
  return impl_->save(prefix);
}
StateMemory CouetteCell::state_memory() const {
  return impl_->state_memory();
}
bool CouetteCell::finished() const {
  return impl_->t >= impl_->p.drive.end_time();
}
std::uint64_t CouetteCell::steps_taken() const {
  return impl_->steps_taken;
}
double CouetteCell::time() const {
  return impl_->t;
}
const StepReport& CouetteCell::last() const {
  return impl_->report;
}
void CouetteCell::set_outer_wall(OuterWall w) {
  if (w == OuterWall::co_rotating && impl_->torque_driven())
    throw std::logic_error("CouetteCell: a co-rotating outer wall needs an angular velocity");
  impl_->outer = w;
}
std::vector<ProfilePoint> CouetteCell::radial_profile(double z, unsigned points) const {
  return impl_->radial_profile(z, points);
}
double CouetteCell::shear_band_width(double z, double fraction) const {
  return impl_->shear_band_width(z, fraction);
}
FieldErrors CouetteCell::errors(const std::function<double(double, double)>& velocity,
                                const std::function<double(double, double)>& shear_rate) const {
  return impl_->errors(velocity, shear_rate);
}
void CouetteCell::for_each_local_stress(
    const std::function<void(double, double, const Mat3&)>& f) const {
  impl_->for_each_local_stress(f);
}
std::string CouetteCell::write_fields(const std::string& directory, const std::string& basename) {
  return impl_->write_fields(directory, basename);
}
std::uint64_t CouetteCell::n_dofs() const {
  return impl_->dof.n_dofs();
}
std::uint64_t CouetteCell::n_active_cells() const {
  return impl_->tria.n_global_active_cells();
}

double shear_band_width(const std::vector<ProfilePoint>& profile, double fraction,
                        double inner_radius, double outer_radius) {
  double peak = 0.0;
  for (const auto& pt : profile)
    peak = std::max(peak, std::abs(pt.shear_rate));
  const double threshold = fraction * peak;
  for (std::size_t k = 1; k < profile.size(); ++k) {
    const double a = std::abs(profile[k - 1].shear_rate), b = std::abs(profile[k].shear_rate);
    if (a >= threshold && b < threshold && peak > 0.0) {
      const double r =
          profile[k - 1].r + (a - threshold) / (a - b) * (profile[k].r - profile[k - 1].r);
      return r - inner_radius;
    }
  }
  return outer_radius - inner_radius;
}

} // namespace enduring::fem
