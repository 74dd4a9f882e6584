#include "dem/run/dem_main.hpp"

#include "common/error.hpp"
#include "dem/prepare.hpp"
#include "dem/run/checkpoint.hpp"
#include "dem/run/ensemble.hpp"
#include "dem/run/run_file.hpp"
#include "dem/run/run_parameters.hpp"
#include "dem/run/state.hpp"
#include "dem/run/vtu.hpp"
#include "dem/simulation.hpp"

#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <iostream>
#include <memory>
#include <mpi.h>
#include <optional>
#include <string>
#include <unistd.h>
#include <vector>

namespace enduring::dem {

namespace {

volatile std::sig_atomic_t stop_signal = 0;
extern "C" void on_signal(int sig) {
  stop_signal = sig;
}

std::string format_seconds(double s) {
  char buf[32];
  if (s < 120)
    std::snprintf(buf, sizeof buf, "%.0fs", s);
  else if (s < 7200)
    std::snprintf(buf, sizeof buf, "%.0fm%02.0fs", std::floor(s / 60), std::fmod(s, 60));
  else
    std::snprintf(buf, sizeof buf, "%.1fh", s / 3600);
  return buf;
}

System prepare(const PreparationSpec& p) {
  const double mass = sphere_mass(p);
  const RadiusDistribution sizes = radius_distribution(p);
  System s;
  if (p.method == "fcc") {
    s = fcc_lattice(int(std::lround(std::cbrt(double(p.particles) / 4.0))), p.volume_fraction,
                    p.radius, mass);
  } else if (sizes.monodisperse()) {
    s = random_placement(p.particles, p.volume_fraction, p.seed, p.radius, mass);
  } else {
    const std::vector<double> radii = draw_radii(p.particles, sizes, radii_seed(p));
    s = random_placement(radii, constant_density_masses(radii, p.radius, mass), p.volume_fraction,
                         p.seed);
  }
  assign_random_velocities(s, p.velocity, p.seed + 1);
  return s;
}

/// Preparation = state: the time step was checked against the stiffest pair of the radius keys;
/// refuses a state with smaller or lighter spheres than those keys give (its stiffest pair
/// could be stiffer).
void check_state_sizes(const System& s, const PreparationSpec& p) {
  const RadiusDistribution sizes = radius_distribution(p);
  const double r_min = sizes.min();
  const double q = r_min / p.radius;
  const double m_min = sphere_mass(p) * (q * q * q);
  const double tol = 1.0 - 1e-12;
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (s.radius[i] < tol * r_min)
      throw InputError("Particles/Radius", parameter_text(p.radius),
                       "the state has a sphere of radius " + parameter_text(s.radius[i]) +
                           ", below the smallest radius " + parameter_text(r_min) +
                           " of Radius, Radius distribution and Radius spread, which set the "
                           "time step rule: give the sizes the state was made with");
    if (s.mass[i] < tol * m_min)
      throw InputError("Particles/Density", parameter_text(p.density),
                       "the state has a sphere of mass " + parameter_text(s.mass[i]) +
                           ", below the smallest mass " + parameter_text(m_min) +
                           " of the radius keys and Density, which set the time step rule: give "
                           "the sizes and density the state was made with");
  }
}

/// Initializes MPI if nobody has (a plain run is a one-rank world) and finalizes what it began.
struct MpiSession {
  bool owner = false;
  int rank = 0, size = 1;
  MpiSession() {
    int initialized = 0;
    MPI_Initialized(&initialized);
    if (!initialized) {
      MPI_Init(nullptr, nullptr);
      owner = true;
    }
    MPI_Comm_rank(MPI_COMM_WORLD, &rank);
    MPI_Comm_size(MPI_COMM_WORLD, &size);
  }
  ~MpiSession() {
    // Leaving by an exception: no MPI_Finalize, which would wait for ranks that are still
    // running; the program's error handler aborts them all (validation/cli/main.cpp).
    if (owner && std::uncaught_exceptions() == 0)
      MPI_Finalize();
  }
};

} // namespace

int dem_main(const std::vector<std::string>& args) {
  params::Registry registry;
  declare_run_parameters(registry);
  std::string case_file, output;
  bool quiet = false, restart = false;
  std::uint64_t stop_after_steps = 0; // test hook: behave as if signalled after this many steps
  if (!args.empty() && args[0] == "--merge") {
    if (args.size() < 3)
      throw InputError("--merge", "", "enduring dem --merge OUT.h5 REPLICA.h5 [REPLICA.h5 ...]");
    merge_replicas(std::vector<std::string>(args.begin() + 2, args.end()), args[1]);
    std::cout << "enduring dem: merged " << args.size() - 2 << " replicas into " << args[1] << "\n";
    return 0;
  }
  for (std::size_t i = 0; i < args.size(); ++i) {
    if (args[i] == "--print-parameters") {
      registry.print_defaults(std::cout);
      return 0;
    } else if (args[i] == "-o" && i + 1 < args.size()) {
      output = args[++i];
    } else if (args[i] == "--quiet") {
      quiet = true;
    } else if (args[i] == "--restart") {
      restart = true;
    } else if (args[i] == "--stop-after-steps" && i + 1 < args.size()) {
      stop_after_steps = std::stoull(args[++i]);
    } else if (!args[i].empty() && args[i][0] == '-') {
      throw InputError("argument", args[i],
                       "one of CASE.prm, -o RUN.h5, --restart, --quiet, --print-parameters, "
                       "--merge OUT.h5 REPLICA.h5...");
    } else if (case_file.empty()) {
      case_file = args[i];
    } else {
      throw InputError("argument", args[i], "only one case file");
    }
  }
  if (case_file.empty())
    throw InputError("case file", "", "usage: enduring dem CASE.prm [-o RUN.h5]");
  registry.parse_file(case_file);
  RunSpec spec = read_run_parameters(registry);
  if (!output.empty())
    spec.output.file = output;
  const std::filesystem::path out = spec.output.file;
  if (!out.parent_path().empty() && !std::filesystem::is_directory(out.parent_path()))
    throw InputError("Output/File", spec.output.file, "its directory must exist");

  // Under MPI each rank runs one replica with its own seed and file; rank 0 merges them when
  // all are done.
  const MpiSession mpi;
  const std::string merged_file = spec.output.file;
  if (mpi.size > 1) {
    spec.preparation.seed += 1000003ull * std::uint64_t(mpi.rank);
    spec.config.seed += 1000003ull * std::uint64_t(mpi.rank);
    spec.output.file = replica_file(merged_file, mpi.rank);
    quiet = quiet || mpi.rank != 0;
  }
  const std::string ckpt = checkpoint_file(spec.output.file);
  if (!restart && std::filesystem::exists(ckpt))
    throw InputError("Output/File", spec.output.file,
                     "an unfinished run left the checkpoint " + ckpt +
                         ": continue it with --restart, or remove it to start again");
  std::optional<LoadedCheckpoint> loaded;
  if (restart)
    loaded = read_checkpoint(ckpt, spec.resolved); // InputError before any work
  std::optional<BranchState> branch;
  if (spec.preparation.method == "state") { // on --restart too: its strain sets the clock
    const auto& files = spec.preparation.state_files;
    if (files.size() != 1 && files.size() != std::size_t(mpi.size))
      throw InputError("Particles/State file", std::to_string(files.size()) + " files",
                       "one state file, or one per MPI rank (" + std::to_string(mpi.size) + ")");
    branch = read_state(files.size() == 1 ? files[0] : files[std::size_t(mpi.rank)],
                        spec.config.contact, spec.config.seed);
    check_state_sizes(branch->checkpoint.system, spec.preparation);
    spec.config.initial_strain = branch->strain;
  }

  // All input is good: from here on, work.
  const auto& st = spec.statistics_settings;
  DriverState plan;
  std::unique_ptr<stats::AgeStatistics> statistics;
  std::unique_ptr<Simulation> sim_ptr;
  std::unique_ptr<RunFileWriter> writer_ptr;
  if (loaded) {
    branch.reset();
    plan = loaded->driver;
    sim_ptr = std::make_unique<Simulation>(spec.config, loaded->sim);
    writer_ptr =
        std::make_unique<RunFileWriter>(spec.output.file, plan.rows, plan.snapshots, plan.last_time,
                                        plan.last_formed, plan.last_broken);
    statistics = std::move(loaded->statistics);
    if (statistics)
      sim_ptr->add_observer(*statistics);
    loaded.reset();
  } else {
    sim_ptr = branch ? std::make_unique<Simulation>(spec.config, branch->checkpoint)
                     : std::make_unique<Simulation>(spec.config, prepare(spec.preparation));
    branch.reset();
    writer_ptr = std::make_unique<RunFileWriter>(spec.output.file, spec.resolved, *sim_ptr);
    // The contact-age statistics observe every contact event and sample all contacts at
    // their own interval over their window (dem/stats/).
    if (spec.statistics) {
      statistics = std::make_unique<stats::AgeStatistics>(st);
      const double end = spec.config.shear.end_time();
      statistics->initialise(sim_ptr->system().box.volume(), sim_ptr->system().size(),
                             spec.config.shear.value(std::min(st.window_start, end)));
      sim_ptr->add_observer(*statistics);
    }
  }
  Simulation& sim = *sim_ptr;
  RunFileWriter& writer = *writer_ptr;

  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  const bool progress = !quiet && isatty(STDERR_FILENO);
  const double end = spec.config.shear.end_time();
  const double interval = spec.output.sample_interval;
  // Per replica (run.replicaR.h5 -> run.replicaR_NNNN.vtu): ranks never share a file name.
  const std::filesystem::path run_path = spec.output.file;
  const std::string stem = run_path.stem().string();
  auto take_snapshot = [&]() {
    writer.snapshot(sim);
    if (spec.output.vtu) {
      char name[64];
      std::snprintf(name, sizeof name, "_%04zu.vtu", plan.vtus.size());
      const std::filesystem::path vtu = run_path.parent_path() / (stem + name);
      write_vtu(vtu.string(), sim);
      plan.vtus.emplace_back(sim.time(), vtu.filename().string());
      write_pvd((run_path.parent_path() / (stem + ".pvd")).string(), plan.vtus);
    }
  };
  auto save = [&]() {
    writer.flush();
    plan.rows = writer.samples();
    plan.snapshots = writer.snapshots();
    plan.last_time = writer.last_time();
    plan.last_formed = writer.last_formed();
    plan.last_broken = writer.last_broken();
    write_checkpoint(ckpt, spec.resolved, sim.checkpoint(), plan, statistics.get());
  };

  const auto wall0 = std::chrono::steady_clock::now();
  const std::uint64_t steps0 = sim.steps();
  auto last_flush = wall0, last_checkpoint = wall0;
  const std::vector<double>& snaps = spec.output.snapshot_times;
  if (!loaded && sim.steps() == 0 && writer.samples() == 0) {
    writer.sample(sim);
    while (plan.next_snapshot < snaps.size() && snaps[plan.next_snapshot] <= 0.0) {
      take_snapshot();
      ++plan.next_snapshot;
    }
  }
  auto next_stats = [&]() {
    if (!statistics || statistics->finished())
      return double(INFINITY);
    const double t = st.window_start + double(plan.next_statistics) * st.interval;
    return t <= st.window_end + 0.5 * st.interval ? std::min(t, end) : double(INFINITY);
  };
  if (statistics && sim.steps() == 0 && next_stats() <= 0.0) {
    statistics->evaluate(sim);
    ++plan.next_statistics;
  }
  // Targets in time order: samples at k x interval (and at the end), snapshots where asked,
  // contact samples of the statistics over their window.
  while (true) {
    const double t_sample = std::min(end, double(plan.next_sample) * interval);
    const double t_snap =
        plan.next_snapshot < snaps.size() ? snaps[plan.next_snapshot] : double(INFINITY);
    const double t_stats = next_stats();
    const double t_state = plan.next_state < spec.output.state_times.size()
                               ? spec.output.state_times[plan.next_state]
                               : double(INFINITY);
    const double target = std::min({t_sample, t_snap, t_stats, t_state});
    sim.advance_to(target);
    if (target == t_state) {
      write_state(state_file(spec.output.file, plan.next_state), spec.resolved, sim,
                  spec.config.contact);
      ++plan.next_state;
    }
    if (target == t_stats) {
      statistics->evaluate(sim);
      ++plan.next_statistics;
      if (sim.time() >= st.window_end - 0.5 * spec.config.dt && !statistics->finished())
        statistics->finish(sim);
    }
    if (target == t_snap) {
      take_snapshot();
      ++plan.next_snapshot;
    }
    if (target == t_sample) {
      writer.sample(sim);
      ++plan.next_sample;
    }
    if (target == end && t_sample == end)
      break;
    const auto now = std::chrono::steady_clock::now();
    const double wall = std::chrono::duration<double>(now - wall0).count();
    if (std::chrono::duration<double>(now - last_flush).count() > 1.0) {
      writer.flush();
      last_flush = now;
      if (progress) {
        const double rate = double(sim.steps() - steps0) / wall;
        const double eta = (end - sim.time()) / spec.config.dt / rate;
        std::fprintf(stderr,
                     "\r  t = %.4g / %.4g (%.1f%%), %.0f steps/s, %zu contacts, ETA %s\x1b[K",
                     sim.time(), end, 100.0 * sim.time() / end, rate, sim.contacts().active(),
                     format_seconds(eta).c_str());
      }
    }
    if (spec.output.checkpoint_seconds > 0 &&
        std::chrono::duration<double>(now - last_checkpoint).count() >
            spec.output.checkpoint_seconds) {
      save();
      last_checkpoint = now;
    }
    if (stop_after_steps > 0 && sim.steps() >= stop_after_steps)
      stop_signal = SIGTERM;
    if (stop_signal) {
      save();
      if (progress)
        std::fprintf(stderr, "\n");
      std::cerr << "enduring dem: stopped by signal " << stop_signal << " at t = " << sim.time()
                << "; checkpoint " << ckpt << " written (continue with --restart); the partial "
                << "run file " << spec.output.file << ".part is readable\n";
      return 128 + stop_signal;
    }
  }
  if (progress)
    std::fprintf(stderr, "\n");
  if (statistics) {
    if (!statistics->finished())
      statistics->finish(sim);
    writer.write_statistics(*statistics);
  }
  writer.commit();
  std::filesystem::remove(ckpt);
  if (spec.output.csv) {
    std::filesystem::path csv = spec.output.file;
    csv.replace_extension(".csv");
    export_series_csv(spec.output.file, csv.string());
  }
  if (mpi.size > 1) {
    MPI_Barrier(MPI_COMM_WORLD);
    if (mpi.rank == 0) {
      std::vector<std::string> files;
      for (int r = 0; r < mpi.size; ++r)
        files.push_back(replica_file(merged_file, r));
      merge_replicas(files, merged_file);
    }
  }
  const double wall =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  if (!quiet)
    std::cout << "enduring dem: " << sim.system().size() << " spheres, " << sim.steps()
              << " steps to t = " << sim.time() << " in " << format_seconds(wall) << " ("
              << double(sim.steps() - steps0) * double(sim.system().size()) / wall
              << " particle-steps/s); wrote " << merged_file
              << (mpi.size > 1 ? " (ensemble of " + std::to_string(mpi.size) + " replicas)" : "")
              << "\n";
  return 0;
}

} // namespace enduring::dem
