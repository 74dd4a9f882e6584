// `enduring bench fem`: the Couette cell of issue #6 with the age-spectrum law (the documented
// example law, law::Parameters::example()) at every quadrature point.
//
//   - refinement study: the axisymmetric cell R_i = 1, R_o = 2, H = 1, no-slip bottom, Q2 on a
//     graded 16 x 8 coarse mesh refined 0, 1, 2 times (561, 2145, 8385 dofs; Omega = 0.1,
//     dt = 0.02, 25 warm-up steps): seconds per time step, Newton
//     iterations per step, AMG-preconditioned GMRES iterations per linear solve (they should
//     stay flat), the law's share of a step (time inside Material::step, measured by a timing
//     wrapper) and the law state's memory per quadrature point (MaterialState::bytes(): the
//     parameters and scratch are the material's, stored once per rank);
//   - 2-rank speed-up at >= 1e5 degrees of freedom (Q2 on 32 x 16 refined 3 times: 131841
//     dofs), with the law, the same steps on 1 and on 2 MPI ranks (mpirun -np 2 of this
//     program); with --maxwell also with the built-in Maxwell material (G = tau = 1, free-slip
//     bottom; the law is cheap, so solver-dominated; it diverged in its first step before
//     Newton's predictor, see CouetteCell::Impl::predictor_constraints);
//   - per rank and phase the CPU seconds of a step (StepReport::cpu: material, rest of the
//     assembly, AMG setup, Krylov, total; CLOCK_THREAD_CPUTIME_ID) and the owned points: the
//     balance and the CPU-time speed-up (1-rank total over the slowest rank's total), which
//     unlike the wall clock hardly depends on other load (MPI waits count as CPU time since
//     Open MPI polls, so a descheduled partner inflates the 2-rank figure: a lower bound).
//
// The parent process does not initialise MPI: it runs each part as a child (`fem_bench --part
// ...`, under mpirun for 2 ranks), collects the children's `key: value` lines, and prints
// them with the machine-readable summary last. Timed steps follow untimed warm-up steps (the
// law's cohorts fill in over the first steps); each figure is the median over the timed steps.
#include "fem/age_spectrum_material.hpp"
#include "fem/couette_cell.hpp"
#include "fem/maxwell.hpp"

#include <deal.II/base/mpi.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <sstream>
#include <string>
#include <sys/wait.h>
#include <unistd.h>
#include <vector>

using namespace enduring;
using namespace enduring::fem;

namespace {

using Clock = std::chrono::steady_clock;

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n == 0 ? 0.0 : (n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]));
}

// Forwards to a material and accumulates the time spent in step() (the law's share).
class TimedMaterial : public Material {
public:
  explicit TimedMaterial(std::shared_ptr<const Material> m) : m_(std::move(m)) {}
  std::unique_ptr<MaterialState> create_state() const override { return m_->create_state(); }
  MaterialResponse step(MaterialState& s, const Mat3& L, double dt, bool perturbed) const override {
    const auto t0 = Clock::now();
    MaterialResponse r = m_->step(s, L, dt, perturbed);
    seconds += std::chrono::duration<double>(Clock::now() - t0).count();
    return r;
  }
  MaterialResponse step(MaterialState& s, const Mat3& L, double dt, bool perturbed,
                        TangentColumns columns) const override {
    const auto t0 = Clock::now();
    MaterialResponse r = m_->step(s, L, dt, perturbed, columns);
    seconds += std::chrono::duration<double>(Clock::now() - t0).count();
    return r;
  }
  Mat3 advance(MaterialState& s, const Mat3& L, double dt, bool perturbed) const override {
    const auto t0 = Clock::now();
    const Mat3 r = m_->advance(s, L, dt, perturbed);
    seconds += std::chrono::duration<double>(Clock::now() - t0).count();
    return r;
  }
  std::string describe() const override { return m_->describe(); }
  mutable double seconds = 0.0;

private:
  std::shared_ptr<const Material> m_;
};

CellParameters bench_cell(unsigned radial, unsigned axial, unsigned refinements,
                          BottomWall bottom) {
  CellParameters p;
  p.inner_radius = 1.0;
  p.outer_radius = 2.0;
  p.height = 1.0;
  p.radial_cells = radial;
  p.axial_cells = axial;
  p.radial_grading = 2.0;
  p.global_refinements = refinements;
  p.degree = 2;
  p.bottom = bottom;
  p.time_step = 0.02;
  p.linear_tolerance = 1e-10;
  p.newton_tolerance = 1e-8;
  p.drive = Schedule::parse("steady(rate=0.1, duration=1000)", DrivenQuantity::angular_velocity);
  return p;
}

std::shared_ptr<const Material> make_material(const std::string& name) {
  if (name == "maxwell")
    return std::make_shared<JaumannMaxwell>(MaxwellParameters{});
  return std::make_shared<AgeSpectrumMaterial>(law::Parameters::example());
}

// One case: warm-up steps, then timed steps; prints `key: value` lines (rank 0).
void run_case(const std::string& tag, const std::string& material_name, unsigned radial,
              unsigned axial, unsigned refinements, unsigned warmup, unsigned steps,
              BottomWall bottom = BottomWall::no_slip) {
  const MPI_Comm comm = MPI_COMM_WORLD;
  const bool root = dealii::Utilities::MPI::this_mpi_process(comm) == 0;
  const auto material = make_material(material_name);
  auto timed = std::make_shared<TimedMaterial>(material);
  const auto t_setup = Clock::now();
  CouetteCell cell(comm, bench_cell(radial, axial, refinements, bottom), timed);
  const double setup = std::chrono::duration<double>(Clock::now() - t_setup).count();
  for (unsigned n = 0; n < warmup; ++n)
    cell.step();
  std::vector<double> seconds, law_share, solver_share, newton, linear;
  const auto ranks = dealii::Utilities::MPI::n_mpi_processes(comm);
  // Per rank and phase (StepReport::cpu, then the owned points), one value per timed step.
  constexpr unsigned phases = 6;
  const char* phase_names[phases] = {"cpu_material", "cpu_assembly", "cpu_amg_setup",
                                     "cpu_krylov",   "cpu_total",    "points"};
  std::vector<std::vector<double>> cpu(ranks * phases);
  for (unsigned n = 0; n < steps; ++n) {
    MPI_Barrier(comm);
    timed->seconds = 0.0;
    const auto t0 = Clock::now();
    const StepReport& s = cell.step();
    const double wall = std::chrono::duration<double>(Clock::now() - t0).count();
    // The slowest rank sets the pace; the law's share on rank 0.
    seconds.push_back(dealii::Utilities::MPI::max(wall, comm));
    law_share.push_back(timed->seconds / wall);
    solver_share.push_back(s.linear_seconds / wall);
    newton.push_back(s.newton_iterations);
    linear.push_back(double(s.linear_iterations) / std::max(1u, s.newton_iterations));
    const double mine[phases] = {s.cpu.material, s.cpu.assembly, s.cpu.amg_setup,
                                 s.cpu.krylov,   s.cpu.total,    double(s.local_points)};
    std::vector<double> all(ranks * phases);
    MPI_Gather(mine, phases, MPI_DOUBLE, all.data(), phases, MPI_DOUBLE, 0, comm);
    for (unsigned k = 0; k < all.size(); ++k)
      cpu[k].push_back(all[k]);
  }
  const StateMemory memory = cell.state_memory();
  if (!root)
    return;
  std::cout << std::setprecision(5) << tag << "_ranks: " << ranks << "\n"
            << tag << "_dofs: " << cell.n_dofs() << "\n"
            << tag << "_cells: " << cell.n_active_cells() << "\n"
            << tag << "_setup_seconds: " << setup << "\n"
            << tag << "_seconds_per_step: " << median(seconds) << "\n"
            << tag << "_newton_per_step: " << median(newton) << "\n"
            << tag << "_linear_per_solve: " << median(linear) << "\n"
            << tag << "_law_share: " << median(law_share) << "\n"
            << tag << "_solver_share: " << median(solver_share) << "\n"
            << tag << "_state_bytes_per_point: "
            << double(memory.bytes) / double(std::max<std::uint64_t>(1, memory.points)) << "\n"
            << tag << "_points: " << memory.points << "\n";
  if (const auto* a = dynamic_cast<const AgeSpectrumMaterial*>(material.get()))
    std::cout << tag << "_shared_bytes_per_rank: " << a->shared_bytes() << "\n";
  // CPU seconds per step of each rank by phase (medians over the timed steps): judges the
  // parallel efficiency independently of the machine's load.
  for (unsigned rank = 0; rank < ranks; ++rank)
    for (unsigned ph = 0; ph < phases; ++ph)
      std::cout << tag << "_" << phase_names[ph] << "_rank" << rank << ": "
                << median(cpu[rank * phases + ph]) << "\n";
  std::cout << std::flush;
}

std::string self_path() {
  char buf[4096];
  const ssize_t n = readlink("/proc/self/exe", buf, sizeof buf - 1);
  if (n <= 0)
    throw std::runtime_error("fem_bench: cannot find its own executable");
  buf[n] = '\0';
  return buf;
}

// Runs a child and returns its `key: value` lines (its whole output is echoed).
std::map<std::string, double> run_child(const std::string& command) {
  char name[] = "/tmp/enduring_fem_bench_XXXXXX";
  const int fd = mkstemp(name);
  if (fd < 0)
    throw std::runtime_error("fem_bench: cannot create a temporary file");
  close(fd);
  std::cout << "$ " << command << std::endl;
  const int status = std::system((command + " > " + name + " 2>&1").c_str());
  std::ifstream in(name);
  std::map<std::string, double> values;
  for (std::string line; std::getline(in, line);) {
    std::cout << "  " << line << "\n";
    const auto colon = line.find(": ");
    if (colon != std::string::npos && line.find(' ') > colon) {
      try {
        values[line.substr(0, colon)] = std::stod(line.substr(colon + 2));
      } catch (const std::exception&) {
      }
    }
  }
  std::remove(name);
  if (status != 0)
    throw std::runtime_error("fem_bench: child failed: " + command);
  return values;
}

std::string load_average() {
  std::ifstream in("/proc/loadavg");
  std::string a, b, c;
  in >> a >> b >> c;
  return a + " " + b + " " + c;
}

int orchestrate(unsigned steps, unsigned warmup, bool skip_speedup, bool with_maxwell) {
  const std::string self = self_path();
  const std::string mpirun = "mpirun --allow-run-as-root --oversubscribe -np 2 ";
  const std::string args = " --steps " + std::to_string(steps) +
                           (warmup ? " --warmup " + std::to_string(warmup) : std::string());
  std::cout << "FEM benchmark (issue #6): load average before " << load_average() << std::endl;
  std::map<std::string, double> v;
  for (unsigned level = 0; level < 3; ++level) {
    const auto r = run_child(self + " --part refine" + std::to_string(level) + args);
    v.insert(r.begin(), r.end());
  }
  std::vector<std::string> materials = {"law"};
  if (with_maxwell)
    materials.push_back("maxwell");
  if (!skip_speedup)
    for (const std::string& material : materials) {
      const std::string part = std::string(" --part speedup_") + material;
      auto one = run_child(self + part + args);
      auto two = run_child(mpirun + self + part + args);
      const std::string tag = std::string("speedup_") + material;
      v[tag + "_dofs"] = one[tag + "_dofs"];
      v[tag + "_seconds_1"] = one[tag + "_seconds_per_step"];
      v[tag + "_seconds_2"] = two[tag + "_seconds_per_step"];
      v[tag + "_law_share"] = one[tag + "_law_share"];
      v[tag + "_solver_share"] = one[tag + "_solver_share"];
      v[tag + "_linear_1"] = one[tag + "_linear_per_solve"];
      v[tag + "_linear_2"] = two[tag + "_linear_per_solve"];
      for (const char* phase : {"material", "assembly", "amg_setup", "krylov", "total"}) {
        const std::string key = tag + "_cpu_" + phase;
        v[key + "_1"] = one[key + "_rank0"];
        v[key + "_2"] = std::max(two[key + "_rank0"], two[key + "_rank1"]);
      }
      v[tag + "_points_2_min"] = std::min(two[tag + "_points_rank0"], two[tag + "_points_rank1"]);
      v[tag + "_points_2_max"] = std::max(two[tag + "_points_rank0"], two[tag + "_points_rank1"]);
    }
  std::cout << "load average after " << load_average() << "\n";
  std::cout << std::setprecision(4);
  const auto list = [&](const std::string& key) {
    std::ostringstream o;
    o << std::setprecision(4);
    for (unsigned level = 0; level < 3; ++level)
      o << (level ? " " : "") << v["refine" + std::to_string(level) + "_" + key];
    return o.str();
  };
  std::cout << "fem_dofs: " << list("dofs") << "\n"
            << "fem_seconds_per_step: " << list("seconds_per_step") << "\n"
            << "fem_newton_per_step: " << list("newton_per_step") << "\n"
            << "fem_linear_iterations_per_solve: " << list("linear_per_solve") << "\n"
            << "fem_law_share: " << list("law_share") << "\n"
            << "fem_solver_share: " << list("solver_share") << "\n"
            << "fem_state_bytes_per_point: " << list("state_bytes_per_point") << "\n"
            << "fem_shared_bytes_per_rank: " << v["refine2_shared_bytes_per_rank"] << "\n";
  if (!skip_speedup)
    for (const std::string& material : materials) {
      const std::string tag = std::string("speedup_") + material;
      std::cout << "fem_" << material << "_speedup_dofs: " << v[tag + "_dofs"] << "\n"
                << "fem_" << material << "_seconds_per_step_1_rank: " << v[tag + "_seconds_1"]
                << "\n"
                << "fem_" << material << "_seconds_per_step_2_ranks: " << v[tag + "_seconds_2"]
                << "\n"
                << "fem_" << material
                << "_two_rank_speedup: " << v[tag + "_seconds_1"] / v[tag + "_seconds_2"] << "\n";
      // CPU seconds per step by phase, "1 rank / slowest of 2 ranks".
      for (const char* phase : {"material", "assembly", "amg_setup", "krylov", "total"}) {
        const std::string key = tag + "_cpu_" + phase;
        std::cout << "fem_" << material << "_cpu_" << phase << "_1_vs_2_ranks: " << v[key + "_1"]
                  << " " << v[key + "_2"] << "\n";
      }
      std::cout << "fem_" << material
                << "_two_rank_cpu_speedup: " << v[tag + "_cpu_total_1"] / v[tag + "_cpu_total_2"]
                << "\n"
                << "fem_" << material << "_points_per_rank_min_max: " << v[tag + "_points_2_min"]
                << " " << v[tag + "_points_2_max"] << "\n";
    }
  return 0;
}

} // namespace

int main(int argc, char** argv) {
  std::string part;
  unsigned steps = 3, warmup = 0;   // 0: the parts' defaults
  unsigned speedup_refinements = 3; // --speedup-refinements N (studies at smaller sizes)
  bool skip_speedup = false, with_maxwell = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--part" && i + 1 < argc)
      part = argv[++i];
    else if (a == "--steps" && i + 1 < argc)
      steps = static_cast<unsigned>(std::max(1, std::atoi(argv[++i])));
    else if (a == "--warmup" && i + 1 < argc)
      warmup = static_cast<unsigned>(std::max(1, std::atoi(argv[++i])));
    else if (a == "--speedup-refinements" && i + 1 < argc)
      speedup_refinements = static_cast<unsigned>(std::max(0, std::atoi(argv[++i])));
    else if (a == "--maxwell")
      with_maxwell = true;
    else if (a == "--no-speedup")
      skip_speedup = true;
    else {
      std::cerr << "usage: fem_bench [--steps N] [--warmup N] [--no-speedup] [--maxwell]   "
                   "(enduring bench fem); one part: fem_bench --part refine0|refine1|refine2|"
                   "speedup_law|speedup_maxwell [--speedup-refinements N] [--steps N]\n";
      return 2;
    }
  }
  try {
    if (part.empty())
      return orchestrate(steps, warmup, skip_speedup, with_maxwell);
    dealii::Utilities::MPI::MPI_InitFinalize mpi(argc, argv, 1);
    if (part.rfind("refine", 0) == 0)
      run_case(part, "law", 16, 8, static_cast<unsigned>(std::stoi(part.substr(6))),
               warmup ? warmup : 25, steps);
    else if (part == "speedup_law" || part == "speedup_maxwell")
      run_case(part, part.substr(8), 32, 16, speedup_refinements, warmup ? warmup : 1, steps,
               part == "speedup_maxwell" ? BottomWall::free_slip : BottomWall::no_slip);
    else {
      std::cerr << "fem_bench: unknown part " << part << "\n";
      return 2;
    }
  } catch (const std::exception& e) {
    std::cerr << "fem_bench: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
