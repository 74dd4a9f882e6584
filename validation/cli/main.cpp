// enduring: one program, one subcommand per arrow of the data flow (docs/index.md).
#include "validation/cli/commands.hpp"

#include "bench/dem_bench.hpp"
#include "common/error.hpp"
#include "common/version.hpp"
#include "coupling/fit.hpp"
#include "coupling/point.hpp"
#include "dem/run/dem_main.hpp"
#include "dem/stats/spectra_main.hpp"
#include "fem/couette_main.hpp"

#include <cstdlib>
#include <exception>
#include <iostream>
#include <mpi.h>

namespace enduring::cli {

bool wants_help(const Args& args) {
  for (const auto& a : args)
    if (a == "--help" || a == "-h")
      return true;
  return false;
}

/// An error under MPI with other ranks still running (an ensemble): end them all with the
/// error's exit code instead of leaving them waiting at the next collective call.
int abort_other_ranks(int code) {
  int initialized = 0, finalized = 0, size = 1;
  MPI_Initialized(&initialized);
  MPI_Finalized(&finalized);
  if (initialized && !finalized) {
    MPI_Comm_size(MPI_COMM_WORLD, &size);
    if (size > 1)
      MPI_Abort(MPI_COMM_WORLD, code);
  }
  return code;
}

int run_bench(const Args& args) {
  if (args.empty())
    throw InputError("bench", "", "one of dem, law, fem (see enduring bench --help)");
  const Args rest(args.begin() + 1, args.end());
  if (args[0] == "dem")
    return bench::bench_dem_main(rest);
  if (args[0] == "law") {
    std::string cmd = std::string(ENDURING_BINARY_DIR) + "/bench/law_bench";
    for (const auto& a : rest)
      cmd += " '" + a + "'";
    return std::system(cmd.c_str()) == 0 ? exit_ok : exit_failure;
  }
  if (args[0] == "fem") {
    std::string cmd = std::string(ENDURING_BINARY_DIR) + "/bench/fem_bench";
    for (const auto& a : rest)
      cmd += " '" + a + "'";
    return std::system(cmd.c_str()) == 0 ? exit_ok : exit_failure;
  }
  throw InputError("bench", args[0], "one of dem, law, fem");
}

const std::vector<Command>& commands() {
  static const std::vector<Command> list = {
      {"dem", "run a DEM simulation: case.prm -> run.h5",
       "usage: enduring dem CASE.prm [--print-parameters] [-o RUN.h5]\n"
       "Runs the discrete-element simulation of a sheared granular box described by CASE.prm\n"
       "and writes the stress time series, contact rates and age statistics to RUN.h5.\n"
       "  --print-parameters  print every entry of CASE.prm with its default and range\n"
       "  -o RUN.h5           output file (overrides Output/File)\n"
       "  --quiet             no progress line and no summary\n",
       dem::dem_main, nullptr},
      {"spectra", "summarise the contact-age statistics of a run file",
       "usage: enduring spectra RUN.h5 [--csv DATASET]\n"
       "Prints tau_g and c_s with intervals, where the short-age plateau ends, and the stress\n"
       "carried by old contacts; --csv exports one dataset.\n",
       dem::stats::spectra_main, nullptr},
      {"fit", "calibrate the age-spectrum law from run files: run.h5... -> law.prm",
       "usage: enduring fit RUN.h5 [RUN.h5 ...] -o LAW.prm [options]\n"
       "Fits the law's rates, c_s (Eq. 23), formation rate, stiffness scales, unloading and\n"
       "collisional pressure rates, contact viscosity and onset stress to the age statistics of\n"
       "steady-shear run files (one or several shear rates), writes LAW.prm with the\n"
       "uncertainties as comments and prints the fit report (docs/theory.md, \"Calibration\").\n"
       "  --long-age A                     first age of the long bins (Eq. 23)\n"
       "  --stiffness fabric|isotropic     the loading model (default fabric)\n"
       "  --objective-rate jaumann|green-naghdi\n"
       "  --tangential-ratio X             k_t / k_n (default: the run files')\n"
       "  --min-shear-rate X               gamma_dot_min of gamma_dot_eq\n"
       "  --stress-rate measured|population, --unloading fit|none,\n"
       "  --stress-weissenberg fit|c_s, --collisional-pressure fit|none\n"
       "  --oscillation RUN.h5             (repeatable) an oscillatory run: G', G'' datum\n"
       "  --oscillation-rate X             the steady rate the oscillations start from\n"
       "  --oscillation-loss check|fit     G'' a check or a datum (default: fit with --viscosity "
       "fit)\n"
       "  --viscosity fit|none             contact dashpots in every cohort (default fit)\n"
       "  --quasi-static-formation on|off  nu per unit strain constant below the slowest run\n"
       "                                   (default on)\n"
       "  --short-rates linear|constant    short-age rates r0 + r1 gamma_dot_eq across the runs\n"
       "                                   (default linear) or rate-independent\n"
       "  --slope-limit fastest|none       hold falling short rates above the fastest run\n"
       "                                   (default none)\n"
       "  --stiffness-rates interpolated|constant  stiffness scales at the slowest and fastest\n"
       "                                   run, ln-linear between (default constant)\n"
       "  --stiffness-age time|strain|RATE stiffness per bin of age or of strain since the\n"
       "                                   contact formed (default time)\n"
       "  --unloading-age time|strain      unloading slopes per age bin, or per unit strain\n"
       "                                   per stiffness bin (default time; strain needs\n"
       "                                   --stiffness-age strain or RATE)\n"
       "  --run-scatter replicates|none|X  a relative error common to each run's spectrum\n"
       "                                   (default none; replicates: from runs at one rate)\n"
       "  --flow-curve monotone|free       steady flow curve held non-decreasing over the\n"
       "                                   reported rates, or unconstrained (default monotone)\n"
       "  --flow-curve-min-slope S         floor on d ln sigma_xz / d ln gamma_dot (default 0)\n"
       "  --perturbed RUN.h5               c_p, c_f from a stop-then-kicks run (Eqs. 24-28)\n"
       "  --perturbed-min-age A            youngest age of its hazard fit (default 1)\n"
       "  --c-p X, --c-f X                 Eqs. 24-25 given instead\n"
       "  --check RUN.h5                   a held-out run: the law's prediction against it\n"
       "  --quiet                          no report\n",
       law::fit_main, nullptr},
      {"point", "drive the law at a material point: law.prm + schedule -> point.h5",
       "usage: enduring point LAW.prm SCHEDULE.prm [-o POINT.h5]\n"
       "Runs the age-spectrum law in simple shear under the schedule of SCHEDULE.prm (subsection\n"
       "Schedule and `set Time step`) and writes the /stress series of a run file.\n",
       law::point_main, nullptr},
      {"couette", "run the deal.II Couette cell: cell.prm + law.prm -> couette.h5 + VTU",
       "usage: enduring couette CELL.prm (--law LAW.prm | --material maxwell) [-o OUT.h5]\n"
       "       [--print-parameters]   (mpirun -n N enduring couette ... for N ranks)\n"
       "Runs the axisymmetric Couette cell with the law at every quadrature point; writes the\n"
       "torque history, radial profiles, CSV and VTU/PVTU fields with a .pvd record.\n",
       fem::couette_main, nullptr},
      {"validate", "run the validation suite and write build/report/",
       "usage: enduring validate [--tier quick|paper] [--cases NAME...] [--jobs N] [--estimate]\n"
       "                         [--output DIR]   (default build/report)\n"
       "Runs the validation cases in validation/cases/ and writes build/report/index.html and\n"
       "build/report/results.json. Exits 1 when a criterion fails.\n",
       run_validate, nullptr},
      {"report", "regenerate the report from stored results",
       "usage: enduring report\n"
       "Regenerates build/report/index.html from build/report/results.json and the stored case\n"
       "outputs in build/validation/, without rerunning anything.\n",
       run_report, nullptr},
      {"bench", "run the benchmarks (DEM against LAMMPS, the law, the FEM cell)",
       "usage: enduring bench dem [--windows N] [--steps N] [--strain S]\n"
       "       enduring bench law [Google Benchmark options]\n"
       "       enduring bench fem [--steps N] [--warmup N] [--no-speedup] [--maxwell]\n"
       "dem: the dense-shear case of issue #3 against Debian's LAMMPS in the same invocation\n"
       "(ENDURING_LAMMPS overrides the lmp command); law: one law update (issue #5).\n"
       "fem: the Couette cell with the age-spectrum law (issue #6): time per step, AMG\n"
       "iterations over three refinements, the law's share and state size, and the 2-rank\n"
       "speed-up at 1.3e5 dofs (runs mpirun -np 2 itself). Figures go to docs/performance.md.\n",
       run_bench, nullptr},
  };
  return list;
}

void print_help(std::ostream& out) {
  out << "enduring " << version() << " (" << git_sha() << ")\n"
      << "Dense granular rheology: DEM with contact ages, the age-spectrum law, a deal.II "
         "Couette cell, validation.\n\n"
      << "usage: enduring SUBCOMMAND [ARGS]   (enduring SUBCOMMAND --help for its options)\n\n"
      << "subcommands:\n";
  for (const auto& c : commands())
    out << "  " << c.name << std::string(10 - std::string(c.name).size(), ' ') << c.summary
        << (c.run ? "" : " [not built yet]") << "\n";
  out << "\noptions:\n  --help      this text\n  --version   version and git commit\n";
}

} // namespace enduring::cli

int main(int argc, char** argv) {
  using namespace enduring;
  using namespace enduring::cli;
  Args args(argv + 1, argv + argc);
  if (args.empty() || args[0] == "--help" || args[0] == "-h" || args[0] == "help") {
    print_help(std::cout);
    return args.empty() ? exit_bad_input : exit_ok;
  }
  if (args[0] == "--version") {
    std::cout << "enduring " << version() << " (git " << git_sha() << ")\n";
    return exit_ok;
  }
  for (const auto& c : commands()) {
    if (args[0] != c.name)
      continue;
    const Args rest(args.begin() + 1, args.end());
    if (wants_help(rest)) {
      std::cout << c.usage;
      if (!c.run)
        std::cout << "(not built yet: " << c.missing << ")\n";
      return exit_ok;
    }
    if (!c.run) {
      std::cerr << "enduring " << c.name << ": not built yet (" << c.missing << ")\n";
      return exit_bad_input;
    }
    try {
      return c.run(rest);
    } catch (const InputError& e) {
      std::cerr << "enduring " << c.name << ": error: " << e.what() << "\n";
      return abort_other_ranks(exit_bad_input);
    } catch (const std::exception& e) {
      std::cerr << "enduring " << c.name << ": failed: " << e.what() << "\n";
      return abort_other_ranks(exit_failure);
    }
  }
  std::cerr
      << "enduring: unknown subcommand '" << args[0]
      << "' (one of dem, spectra, fit, point, couette, validate, report, bench; see --help)\n";
  return exit_bad_input;
}
