// Toolchain check (foundation issue): deal.II 9.4 with p4est, PETSc and MPI on 2 ranks.
// Solves -Laplace(u) = f on the unit square with u = sin(pi x) sin(pi y) (f = 2 pi^2 u),
// homogeneous Dirichlet data, FE_Q(1) on a parallel::distributed::Triangulation, PETSc CG
// preconditioned with BoomerAMG. Checks the L2 error against the exact solution: it must be
// small and fall at the theoretical rate 2 (h^{p+1}) under refinement. Exit code 0 on pass.
#include <deal.II/base/conditional_ostream.h>
#include <deal.II/base/function.h>
#include <deal.II/base/index_set.h>
#include <deal.II/base/quadrature_lib.h>
#include <deal.II/base/utilities.h>
#include <deal.II/distributed/tria.h>
#include <deal.II/dofs/dof_handler.h>
#include <deal.II/dofs/dof_tools.h>
#include <deal.II/fe/fe_q.h>
#include <deal.II/fe/fe_values.h>
#include <deal.II/grid/grid_generator.h>
#include <deal.II/lac/affine_constraints.h>
#include <deal.II/lac/dynamic_sparsity_pattern.h>
#include <deal.II/lac/petsc_precondition.h>
#include <deal.II/lac/petsc_solver.h>
#include <deal.II/lac/petsc_sparse_matrix.h>
#include <deal.II/lac/petsc_vector.h>
#include <deal.II/lac/solver_control.h>
#include <deal.II/lac/sparsity_tools.h>
#include <deal.II/numerics/vector_tools.h>

#include <cmath>
#include <iostream>

using namespace dealii;

namespace {

class Exact : public Function<2> {
public:
  double value(const Point<2>& p, const unsigned int = 0) const override {
    return std::sin(numbers::PI * p[0]) * std::sin(numbers::PI * p[1]);
  }
};

double solve_and_measure(unsigned int refinements, unsigned int& n_dofs, unsigned int& iterations) {
  const MPI_Comm comm = MPI_COMM_WORLD;
  parallel::distributed::Triangulation<2> tria(comm);
  GridGenerator::hyper_cube(tria, 0.0, 1.0);
  tria.refine_global(refinements);

  const FE_Q<2> fe(1);
  DoFHandler<2> dof(tria);
  dof.distribute_dofs(fe);
  n_dofs = dof.n_dofs();
  const IndexSet owned = dof.locally_owned_dofs();
  IndexSet relevant;
  DoFTools::extract_locally_relevant_dofs(dof, relevant);

  AffineConstraints<double> constraints(relevant);
  DoFTools::make_hanging_node_constraints(dof, constraints);
  VectorTools::interpolate_boundary_values(dof, 0, Functions::ZeroFunction<2>(), constraints);
  constraints.close();

  DynamicSparsityPattern dsp(relevant);
  DoFTools::make_sparsity_pattern(dof, dsp, constraints, false);
  SparsityTools::distribute_sparsity_pattern(dsp, owned, comm, relevant);
  PETScWrappers::MPI::SparseMatrix A;
  A.reinit(owned, owned, dsp, comm);
  PETScWrappers::MPI::Vector b(owned, comm), x(owned, comm);

  const QGauss<2> quad(2);
  FEValues<2> fv(fe, quad,
                 update_values | update_gradients | update_quadrature_points | update_JxW_values);
  const unsigned int n = fe.n_dofs_per_cell();
  FullMatrix<double> Ke(n, n);
  Vector<double> fe_rhs(n);
  std::vector<types::global_dof_index> idx(n);
  const Exact exact;
  for (const auto& cell : dof.active_cell_iterators()) {
    if (!cell->is_locally_owned())
      continue;
    fv.reinit(cell);
    Ke = 0;
    fe_rhs = 0;
    for (unsigned int q = 0; q < quad.size(); ++q) {
      const double f = 2.0 * numbers::PI * numbers::PI * exact.value(fv.quadrature_point(q));
      for (unsigned int i = 0; i < n; ++i) {
        for (unsigned int j = 0; j < n; ++j)
          Ke(i, j) += fv.shape_grad(i, q) * fv.shape_grad(j, q) * fv.JxW(q);
        fe_rhs(i) += f * fv.shape_value(i, q) * fv.JxW(q);
      }
    }
    cell->get_dof_indices(idx);
    constraints.distribute_local_to_global(Ke, fe_rhs, idx, A, b);
  }
  A.compress(VectorOperation::add);
  b.compress(VectorOperation::add);

  SolverControl control(1000, 1e-12 * b.l2_norm());
  PETScWrappers::SolverCG cg(control, comm);
  PETScWrappers::PreconditionBoomerAMG amg(A,
                                           PETScWrappers::PreconditionBoomerAMG::AdditionalData());
  cg.solve(A, x, b, amg);
  iterations = control.last_step();
  constraints.distribute(x);

  PETScWrappers::MPI::Vector ghosted(owned, relevant, comm);
  ghosted = x;
  Vector<float> cell_error(tria.n_active_cells());
  VectorTools::integrate_difference(dof, ghosted, exact, cell_error, QGauss<2>(3),
                                    VectorTools::L2_norm);
  return VectorTools::compute_global_error(tria, cell_error, VectorTools::L2_norm);
}

} // namespace

int main(int argc, char** argv) {
  Utilities::MPI::MPI_InitFinalize mpi(argc, argv, 1);
  ConditionalOStream out(std::cout, Utilities::MPI::this_mpi_process(MPI_COMM_WORLD) == 0);
  const unsigned int ranks = Utilities::MPI::n_mpi_processes(MPI_COMM_WORLD);
  out << "ranks: " << ranks << "\n";
  bool ok = ranks == 2;
  double previous = 0.0;
  for (unsigned int r = 4; r <= 7; ++r) {
    unsigned int dofs = 0, its = 0;
    const double e = solve_and_measure(r, dofs, its);
    out << "refinement " << r << ": dofs " << dofs << ", CG iterations " << its << ", L2 error "
        << e;
    if (previous > 0.0) {
      const double rate = std::log2(previous / e);
      out << ", rate " << rate;
      // Q1 elements: the L2 error falls as h^2; allow 2 +- 0.1 for the pre-asymptotic range.
      ok = ok && std::abs(rate - 2.0) < 0.1;
    }
    out << "\n";
    previous = e;
  }
  // At h = 1/128 the Q1 interpolation error bound gives ~ (pi h)^2 / 8 * |u| ~ 1e-4.
  ok = ok && previous < 1e-4;
  out << (ok ? "PASS" : "FAIL") << "\n";
  return ok ? 0 : 1;
}
