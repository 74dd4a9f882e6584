// The dense case of issue #3: 4000 spheres from an FCC lattice at theta_p = 0.6, linear model
// with the paper's defaults, gamma_dot = 0.1, dt = 1e-4, skin 0.2, timed over windows after a
// strain of 2. LAMMPS (Debian's lmp) runs the same state (written as a data file) in the same
// invocation on the same cores: bare and with contact tracking (pair tracker), each on 1 core
// and on 2 MPI ranks. Medians of 5 timed windows; the last lines are machine-readable.
#include "bench/dem_bench.hpp"

#include "common/error.hpp"
#include "dem/prepare.hpp"
#include "dem/simulation.hpp"
#include "dem/stats/age_statistics.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <regex>
#include <sstream>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

namespace enduring::bench {

namespace fs = std::filesystem;

namespace {

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

/// initial_strain: the strain of the given state (its Lees-Edwards offset is L_z times it).
dem::Config bench_config(unsigned threads, double duration, double initial_strain = 0.0) {
  dem::Config c; // paper defaults: K_n = 2e5, R_e = 20.04, mu = 0.3, K_t = 2/7 K_n
  c.initial_strain = initial_strain;
  c.dt = 1e-4;
  c.skin = 0.2;
  c.threads = threads;
  c.shear = Schedule::parse("steady(rate=0.1, duration=" + std::to_string(duration) + ")");
  return c;
}

/// Forwards contact events to the statistics only while on, so that windows with and without
/// the accumulators alternate on one simulation.
struct Gate : dem::ContactObserver {
  dem::stats::AgeStatistics* target = nullptr;
  bool on = false;
  void formed(std::size_t i, std::size_t j, double b, double t) override {
    if (on)
      target->formed(i, j, b, t);
  }
  void broken_with_state(const dem::ContactSample& last, double t) override {
    if (on)
      target->broken_with_state(last, t);
  }
};

/// Steps per second over `windows` windows of `steps` steps, after one untimed window; with
/// statistics, the accumulators sample at their interval (and see every event) in the window.
std::vector<double> time_windows(dem::Simulation& sim, int windows, int steps, Gate* gate = nullptr,
                                 bool statistics = false, bool settle = true) {
  for (int s = 0; settle && s < steps; ++s)
    sim.step();
  std::vector<double> rates;
  for (int w = 0; w < windows; ++w) {
    if (gate)
      gate->on = statistics;
    const auto t0 = std::chrono::steady_clock::now();
    for (int s = 0; s < steps; ++s) {
      sim.step();
      if (statistics)
        gate->target->evaluate(sim);
    }
    const double sec = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    rates.push_back(double(steps) / sec);
    if (gate)
      gate->on = false;
  }
  return rates;
}

/// The state as a LAMMPS data file (atom_style sphere, triclinic box with xz tilt = the
/// Lees-Edwards offset, lab velocities u + gamma_dot z e_x).
void write_lammps_data(const std::string& file, const dem::System& s, double rate) {
  const double L = s.box.length.x();
  double tilt = s.box.le_offset;
  if (tilt >= 0.5 * L)
    tilt -= L;
  std::ofstream o(file);
  o << std::setprecision(17) << "enduring strain-2 state of the dense benchmark case\n\n"
    << s.size() << " atoms\n1 atom types\n\n"
    << -0.5 * L << ' ' << 0.5 * L << " xlo xhi\n"
    << -0.5 * L << ' ' << 0.5 * L << " ylo yhi\n"
    << -0.5 * L << ' ' << 0.5 * L << " zlo zhi\n"
    << "0 " << tilt << " 0 xy xz yz\n\nAtoms # sphere\n\n";
  for (std::size_t i = 0; i < s.size(); ++i) {
    const Vec3& x = s.position[i];
    // The same physical point, x-imaged into the tilted cell.
    double xi = x.x();
    const double sx = xi - tilt * (x.z() + 0.5 * L) / L;
    xi -= std::floor((sx + 0.5 * L) / L) * L;
    const double r = s.radius[i];
    const double rho = s.mass[i] / (4.0 / 3.0 * M_PI * r * r * r);
    o << i + 1 << " 1 " << 2 * r << ' ' << rho << ' ' << xi << ' ' << x.y() << ' ' << x.z() << '\n';
  }
  o << "\nVelocities\n\n";
  for (std::size_t i = 0; i < s.size(); ++i) {
    const Vec3 u = s.velocity[i] + Vec3(rate * s.position[i].z(), 0, 0);
    const Vec3& w = s.spin[i];
    o << i + 1 << ' ' << u.x() << ' ' << u.y() << ' ' << u.z() << ' ' << w.x() << ' ' << w.y()
      << ' ' << w.z() << '\n';
  }
}

struct ChildResult {
  int status = -1;
  long max_rss_kb = 0;
};

/// Runs a shell command and reports its peak resident memory.
ChildResult run_child(const std::string& command) {
  ChildResult r;
  const pid_t pid = fork();
  if (pid == 0) {
    execl("/bin/sh", "sh", "-c", command.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  int status = 0;
  rusage ru{};
  wait4(pid, &status, 0, &ru);
  r.status = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.max_rss_kb = ru.ru_maxrss;
  return r;
}

/// Peak memory of a forked copy of this process that builds a Simulation of `s` (replicated
/// rep^3 times) and runs 1000 steps.
long engine_peak_kb(const dem::System& s, double strain, int rep) {
  const pid_t pid = fork();
  if (pid == 0) {
    // Copies stacked in z are Lees-Edwards images of each other (shifted by the offset in x),
    // so the replicated state is the same sheared packing at the same strain.
    dem::System big;
    const double L = s.box.length.x();
    big.box.length = s.box.length * rep;
    for (int a = 0; a < rep; ++a)
      for (int b = 0; b < rep; ++b)
        for (int c = 0; c < rep; ++c)
          for (std::size_t i = 0; i < s.size(); ++i)
            big.add(s.position[i] + L * Vec3(a, b, c) + Vec3(c * s.box.le_offset, 0, 0) -
                        0.5 * L * (rep - 1) * Vec3::Ones(),
                    s.velocity[i], s.spin[i], s.radius[i], s.mass[i]);
    dem::Simulation sim(bench_config(1, 1000.0, strain), std::move(big));
    for (int k = 0; k < 1000; ++k)
      sim.step();
    _exit(0);
  }
  int status = 0;
  rusage ru{};
  wait4(pid, &status, 0, &ru);
  return ru.ru_maxrss;
}

/// Median particle-steps/s of LAMMPS's timed windows (its "Loop time" lines, first skipped).
double lammps_rate(const std::string& log, std::size_t atoms) {
  std::ifstream in(log);
  const std::regex re(R"(Loop time of ([0-9.eE+-]+) on \d+ procs for (\d+) steps)");
  std::vector<double> rates;
  std::string line;
  std::smatch m;
  while (std::getline(in, line))
    if (std::regex_search(line, m, re))
      rates.push_back(double(atoms) * std::stod(m[2]) / std::stod(m[1]));
  if (rates.size() < 2)
    throw std::runtime_error("LAMMPS log " + log + " has no timed windows");
  rates.erase(rates.begin());
  return median(rates);
}

} // namespace

int bench_dem_main(const std::vector<std::string>& args) {
  int windows = 5, steps = 2000;
  double preshear_strain = 2.0;
  for (std::size_t i = 0; i < args.size(); ++i) {
    if (args[i] == "--windows" && i + 1 < args.size())
      windows = std::stoi(args[++i]);
    else if (args[i] == "--steps" && i + 1 < args.size())
      steps = std::stoi(args[++i]);
    else if (args[i] == "--strain" && i + 1 < args.size())
      preshear_strain = std::stod(args[++i]);
    else
      throw InputError("argument", args[i], "one of --windows N, --steps N, --strain S");
  }
  if (windows < 1 || steps < 1 || preshear_strain < 0)
    throw InputError("--windows/--steps/--strain", "", "positive values");
  const char* lmp = std::getenv("ENDURING_LAMMPS");
  const std::string lammps = lmp ? lmp : "lmp";
  const fs::path dir = fs::path(ENDURING_BINARY_DIR) / "bench" / "dem";
  fs::create_directories(dir);

  // The state at a strain of 2, sheared by enduring itself.
  std::cout << "bench dem: 4000 spheres, FCC at theta_p = 0.6, shearing to strain "
            << preshear_strain << " ..." << std::endl;
  dem::System lattice = dem::fcc_lattice(10, 0.6);
  dem::assign_random_velocities(lattice, 0.1, 1);
  const double t_pre = preshear_strain / 0.1;
  dem::Simulation pre(bench_config(1, t_pre + 1e6), std::move(lattice));
  pre.advance_to(t_pre);
  const dem::System state = pre.system();
  const double state_strain = pre.strain();
  const std::size_t n = state.size();
  std::cout << "  contacts at strain " << state_strain << ": " << pre.contacts().active()
            << ", coordination " << pre.observables().coordination << std::endl;

  // enduring, 1 thread: the pre-sheared simulation itself (contact history intact), with the
  // contact-age statistics of issue #4 on at their default sampling interval (0.01), in
  // windows alternating with windows where they are off.
  dem::stats::AgeStatisticsSettings settings;
  settings.window_start = pre.time();
  settings.window_end = pre.time() + 1e6;
  dem::stats::AgeStatistics statistics(settings);
  statistics.initialise(pre.system().box.volume(), n, 0.1);
  Gate gate;
  gate.target = &statistics;
  pre.add_observer(gate);
  // enduring, 2 threads, from the same positions and velocities (a fresh contact history,
  // settled over one untimed window). Its windows alternate with the 1-thread windows, so that
  // the speed-up is measured side by side. It is destroyed before LAMMPS runs: its thread pool
  // binds this thread to a processor (dem/thread_pool.hpp), which children would inherit.
  std::vector<double> on, off, twos;
  {
    dem::Simulation two(bench_config(2, 1e6, state_strain), state);
    for (int s = 0; s < steps; ++s) {
      pre.step();
      two.step();
    }
    for (int w = 0; w < windows; ++w) {
      on.push_back(time_windows(pre, 1, steps, &gate, true, false)[0]);
      off.push_back(time_windows(pre, 1, steps, &gate, false, false)[0]);
      twos.push_back(time_windows(two, 1, steps, nullptr, false, false)[0]);
    }
  }
  const double ours = median(on) * double(n);
  const double ours_bare = median(off) * double(n);
  const double ours2 = median(twos) * double(n);
  std::cout << "  windows (particle-steps/s), 1 thread bare / 2 threads:";
  for (int w = 0; w < windows; ++w)
    std::cout << ' ' << std::setprecision(3) << off[w] * double(n) << '/' << twos[w] * double(n);
  std::cout << std::endl;

  // LAMMPS from the same state.
  const std::string data = (dir / "strain2.data").string();
  write_lammps_data(data, state, 0.1);
  const std::string deck = std::string(ENDURING_SOURCE_DIR) + "/bench/lammps/dense_shear.in";
  auto lammps_run = [&](const std::string& tag, int ranks, int tracker) {
    const std::string log = (dir / ("lammps_" + tag + ".log")).string();
    std::ostringstream cmd;
    if (ranks > 1)
      cmd << "mpirun --allow-run-as-root --oversubscribe -np " << ranks << ' ';
    cmd << lammps << " -in " << deck << " -log " << log << " -screen none -var data " << data
        << " -var steps " << steps << " -var windows " << windows << " -var tracker " << tracker;
    const ChildResult r = run_child(cmd.str());
    if (r.status != 0)
      throw std::runtime_error("LAMMPS failed (" + cmd.str() + "), see " + log);
    return lammps_rate(log, n);
  };
  std::cout << "  LAMMPS (" << lammps << ") runs ..." << std::endl;
  const double lmp1 = lammps_run("bare_1", 1, 0);
  const double lmp_tracker = lammps_run("tracker_1", 1, 1);
  const double lmp2 = lammps_run("bare_2ranks", 2, 0);
  const double lmp2_tracker = lammps_run("tracker_2ranks", 2, 1);

  // Memory: peak growth per particle from this case to the state replicated 2x2x2.
  const long ours_small = engine_peak_kb(state, state_strain, 1),
             ours_big = engine_peak_kb(state, state_strain, 2);
  auto lammps_peak = [&](int rep) {
    const fs::path in = dir / ("memory_" + std::to_string(rep) + ".in");
    {
      std::ofstream o(in);
      o << "units lj\natom_style sphere\nboundary p p p\ncomm_modify vel yes\nnewton off\n"
        << "box tilt large\nread_data " << data << "\nreplicate " << rep << ' ' << rep << ' ' << rep
        << "\npair_style gran/hooke/history 2e5 NULL 40.08 0.0 0.3 0\npair_coeff * *\n"
        << "neighbor 0.2 bin\nneigh_modify delay 0 every 1 check yes\n"
        << "fix 1 all nve/sphere\nfix 2 all deform 1 xz erate 0.1 remap v\ntimestep 1e-4\n"
        << "thermo 1000\nrun 1000\n";
    }
    const ChildResult r = run_child(lammps + " -in " + in.string() + " -log none -screen none");
    if (r.status != 0)
      throw std::runtime_error("LAMMPS memory run failed: " + in.string());
    return r.max_rss_kb;
  };
  const long lmp_small = lammps_peak(1), lmp_big = lammps_peak(2);
  const double extra = double(7 * n);
  const double bytes = 1024.0 * double(ours_big - ours_small) / extra;
  const double lmp_bytes = 1024.0 * double(lmp_big - lmp_small) / extra;

  std::cout << std::setprecision(4) << "  enduring 1 thread: " << ours << " particle-steps/s\n"
            << "  enduring 2 threads: " << ours2 << "\n  LAMMPS 1 core: " << lmp1
            << "\n  LAMMPS 1 core + pair tracker: " << lmp_tracker
            << "\n  LAMMPS 2 MPI ranks: " << lmp2
            << "\n  LAMMPS 2 MPI ranks + pair tracker: " << lmp2_tracker
            << "\n  peak memory: enduring " << ours_small << " -> " << ours_big << " kB, LAMMPS "
            << lmp_small << " -> " << lmp_big << " kB\n"
            << "  enduring 1 thread without the statistics accumulators: " << ours_bare << "\n";
  // Extra figures first; the issue's lines last, in its order, for scripts.
  std::cout << std::setprecision(6) << "statistics_overhead: " << ours_bare / ours - 1.0 << "\n"
            << "lammps_two_rank_speedup: " << lmp2 / lmp1 << "\n"
            << "lammps_tracker_two_rank_speedup: " << lmp2_tracker / lmp_tracker << "\n"
            << "enduring_particle_steps_per_s: " << ours << "\n"
            << "lammps_particle_steps_per_s: " << lmp1 << "\n"
            << "ratio_vs_lammps: " << ours / lmp1 << "\n"
            << "ratio_vs_lammps_tracker: " << ours / lmp_tracker << "\n"
            << "two_thread_speedup: " << ours2 / ours_bare << "\n"
            << "bytes_per_particle: " << bytes << "\n"
            << "lammps_bytes_per_particle: " << lmp_bytes << "\n";
  return 0;
}

} // namespace enduring::bench
