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
#include <limits>
#include <stdexcept>

namespace enduring::fem {

using namespace dealii;

namespace {

// Boundary ids of the colorized rectangle (r, z).
constexpr types::boundary_id inner_wall = 0, outer_wall = 1, bottom_wall = 2;

// Component (row or column) index of the 9x9 tangent for the local basis (r, theta, z) =
// (0, 1, 2).
constexpr int rt = 3 * 0 + 1, tr = 3 * 1 + 0, tz = 3 * 1 + 2;

struct PointData {
  std::unique_ptr<MaterialState> state;
};

using CellIt = Triangulation<2>::cell_iterator;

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
  CellDataStorage<CellIt, PointData> states, wall_states;
  FullMatrix<double> stress_projection; // quadrature values -> DGQ(p-1) coefficients
  OuterWall outer;
  double t = 0.0, angle = 0.0, velocity_scale = 0.0;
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
    for (unsigned k = 0; k < nr; ++k)
      steps[0].push_back((p.outer_radius - p.inner_radius) * std::pow(q, k) / sum);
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
  // (per radian) and, if with_matrix (a Newton iteration), its Jacobian from the consistent
  // tangent, writing the trial state at every quadrature point; without the matrix (the
  // converged velocity) every point advances and commits (Material::advance). Returns the
  // reaction sum_{wall dofs} R_i of the volume terms (the torque per radian over R_i).
  double assemble_system(double dt, bool perturbed, double mean_torque, bool with_matrix) {
    if (with_matrix)
      matrix = 0;
    rhs = 0;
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
    const double traction =
        mean_torque / (2.0 * units::pi * p.inner_radius * p.inner_radius * p.height);
    double reaction = 0.0;
    for (const auto& cell : dof.active_cell_iterators()) {
      if (!cell->is_locally_owned())
        continue;
      fv.reinit(cell);
      fv.get_function_values(u_ghost, uq);
      fv.get_function_gradients(u_ghost, gq);
      fv.get_function_values(u_old_ghost, uoldq);
      const auto data = states.get_data(cell);
      Ke = 0;
      Re = 0;
      for (unsigned q = 0; q < nq; ++q) {
        const double r = fv.quadrature_point(q)[0], w = fv.JxW(q) * r;
        const Mat3 L = local_velocity_gradient(uq[q], gq[q], r);
        Mat3 stress;
        double c00 = 0.0, c01 = 0.0, c10 = 0.0, c11 = 0.0;
        if (with_matrix) {
          const MaterialResponse m = material->step(*data[q]->state, L, dt, perturbed);
          stress = m.stress;
          c00 = m.tangent(rt, tr);
          c01 = m.tangent(rt, tz);
          c10 = m.tangent(tz, tr);
          c11 = m.tangent(tz, tz);
        } else {
          stress = material->advance(*data[q]->state, L, dt, perturbed);
        }
        const double s_rt = stress(0, 1), s_tz = stress(1, 2);
        const double inertia = p.density * (uq[q] - uoldq[q]) / dt;
        for (unsigned i = 0; i < n; ++i) {
          B0[i] = fv.shape_grad(i, q)[0] - fv.shape_value(i, q) / r;
          B1[i] = fv.shape_grad(i, q)[1];
        }
        for (unsigned i = 0; i < n; ++i) {
          Re(i) += (inertia * fv.shape_value(i, q) + s_rt * B0[i] + s_tz * B1[i]) * w;
          if (with_matrix)
            for (unsigned j = 0; j < n; ++j)
              Ke(i, j) +=
                  (p.density / dt * fv.shape_value(i, q) * fv.shape_value(j, q) +
                   B0[i] * (c00 * B0[j] + c01 * B1[j]) + B1[i] * (c10 * B0[j] + c11 * B1[j])) *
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
              for (unsigned i = 0; i < n; ++i)
                Re(i) -= traction * ffv.shape_value(i, q) * p.inner_radius * ffv.JxW(q);
          }
      if (with_matrix)
        newton_constraints.distribute_local_to_global(Ke, Re, idx, matrix, rhs);
      else
        newton_constraints.distribute_local_to_global(Re, idx, rhs);
    }
    if (with_matrix)
      matrix.compress(VectorOperation::add);
    rhs.compress(VectorOperation::add);
    return Utilities::MPI::sum(reaction, comm);
  }

  // Solves matrix du = -rhs; returns the iteration count.
  unsigned solve(PETScWrappers::MPI::Vector& du) {
    du = 0;
    const double b = rhs.l2_norm();
    if (b == 0.0)
      return 0;
    rhs *= -1.0;
    SolverControl control(10000, p.linear_tolerance * b);
    PETScWrappers::PreconditionBoomerAMG::AdditionalData amg_data;
    amg_data.symmetric_operator = p.linear_solver == LinearSolver::cg;
    PETScWrappers::PreconditionBoomerAMG amg(matrix, amg_data);
    if (p.linear_solver == LinearSolver::cg) {
      PETScWrappers::SolverCG cg(control, comm);
      cg.solve(matrix, du, rhs, amg);
    } else {
      PETScWrappers::SolverGMRES gmres(control, comm,
                                       PETScWrappers::SolverGMRES::AdditionalData(100));
      gmres.solve(matrix, du, rhs, amg);
    }
    newton_constraints.distribute(du);
    return control.last_step();
  }

  // The law at the inner-wall face quadrature points for the converged velocity: the wall
  // torque -2 pi R_i^2 int sigma_rtheta dz and the mean wall velocity. Advances (commits) the
  // wall probes.
  std::pair<double, double> wall_torque_and_velocity(double dt, bool perturbed) {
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
          const Mat3 stress = material->advance(
              *data[q]->state, local_velocity_gradient(uq[q], gq[q], r), dt, perturbed);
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

  const StepReport& step() {
    const StepTiming timing = next_step();
    const double t_next = timing.t_next, dt = timing.dt, mean_drive = timing.mean_drive;
    const bool perturbed = timing.perturbed;
    const double omega = torque_driven() ? 0.0 : mean_drive;

    u_old = u;
    AffineConstraints<double> values(relevant);
    values.merge(hanging);
    dirichlet(values, omega);
    values.close();
    values.distribute(u);

    StepReport r;
    bool converged = false;
    while (!converged) {
      if (r.newton_iterations == p.max_newton_iterations) {
        for_each_state([](MaterialState& s) { s.revert(); });
        u = u_old;
        throw std::runtime_error("Newton did not converge in " +
                                 std::to_string(p.max_newton_iterations) +
                                 " iterations at t = " + std::to_string(t));
      }
      assemble_system(dt, perturbed, mean_drive, true);
      PETScWrappers::MPI::Vector du(owned, comm);
      const auto t0 = std::chrono::steady_clock::now();
      r.linear_iterations += solve(du);
      r.linear_seconds +=
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      u += du;
      ++r.newton_iterations;
      velocity_scale = std::max(velocity_scale, u.l2_norm());
      const double change = du.l2_norm();
      converged = change == 0.0 || change <= p.newton_tolerance * velocity_scale;
    }
    // The law at the converged velocity, committed in place (Material::advance): the points
    // with the reaction, then the wall probes.
    const double reaction = assemble_system(dt, perturbed, mean_drive, false);
    r.torque_reaction = 2.0 * units::pi * p.inner_radius * reaction;
    const auto [torque_wall, wall_velocity] = wall_torque_and_velocity(dt, perturbed);
    r.torque_wall = torque_wall;
    r.angular_velocity = torque_driven() ? wall_velocity / p.inner_radius : omega;
    angle += r.angular_velocity * dt;
    t = t_next;
    ++steps_taken;
    r.time = t;
    r.angle = angle;
    report = r;
    return report;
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
