#include "validation/cases/support.hpp"

#include "common/hdf5.hpp"
#include "common/version.hpp"
#include "dem/stats/jackknife.hpp"

#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <fcntl.h>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <sstream>
#include <stdexcept>
#include <sys/file.h>
#include <unistd.h>

namespace enduring::validation {

namespace fs = std::filesystem;

namespace {

std::string& program_override() {
  static std::string p;
  return p;
}

std::string read_text(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::uint64_t fnv(const std::string& s, std::uint64_t h = 1469598103934665603ull) {
  for (unsigned char c : s) {
    h ^= c;
    h *= 1099511628211ull;
  }
  return h;
}

std::string program() {
  // /proc/PID/exe of this process, not the path it links to: it stays this binary (for the
  // runs and for the cache key) even when a rebuild replaces the file during a long suite.
  return program_override().empty() ? "/proc/" + std::to_string(::getpid()) + "/exe"
                                    : program_override();
}

} // namespace

void set_enduring_program(const std::string& path) {
  program_override() = path;
}

void run_enduring(const std::vector<std::string>& args, int ranks, const std::string& log) {
  const std::string self = program();
  std::string cmd;
  if (ranks > 1)
    cmd = "OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 " +
          std::string(ENDURING_MPIEXEC_CMD) + " -n " + std::to_string(ranks) + " ";
  cmd += "'" + self + "'";
  for (const auto& a : args)
    cmd += " '" + a + "'";
  cmd += " > '" + log + "' 2>&1";
  if (std::system(cmd.c_str()) != 0)
    throw std::runtime_error("`enduring " + args.front() + "` failed; see " + log);
}

Measurement replica_mean(const std::vector<double>& v) {
  Measurement m;
  const double n = double(v.size());
  for (double x : v)
    m.value += x / n;
  if (v.size() > 1) {
    double ss = 0.0;
    for (double x : v)
      ss += (x - m.value) * (x - m.value);
    m.error = std::sqrt(ss / (n - 1) / n);
  }
  return m;
}

SharedRun shared_dem_run(const CaseContext& ctx, const std::string& name, const fs::path& prm,
                         int ranks) {
  const fs::path dir = ctx.work_dir.parent_path() / "shared" / name;
  fs::create_directories(dir);
  std::ostringstream key;
  key << std::hex << fnv(read_text(prm)) << '-' << fnv(read_text(program())) << '-'
      << to_string(ctx.tier) << '-' << ranks << '-' << git_sha();
  SharedRun r;
  r.file = (dir / "run.h5").string();
  // One caller at a time per shared run: the others wait here and then reuse its result.
  const std::string lock = (dir / "lock").string();
  const int fd = ::open(lock.c_str(), O_CREAT | O_RDWR, 0644);
  if (fd < 0 || ::flock(fd, LOCK_EX) != 0)
    throw std::runtime_error("cannot lock " + lock);
  struct Unlock {
    int fd;
    ~Unlock() {
      ::flock(fd, LOCK_UN);
      ::close(fd);
    }
  } unlock{fd};
  if (fs::exists(r.file) && fs::exists(dir / "key") && read_text(dir / "key") == key.str()) {
    r.reused = true;
    return r;
  }
  // A fresh start: no stale run file, replica files or leftover checkpoint of a killed run.
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().filename() != "lock")
      fs::remove_all(e.path());
  const auto start = std::chrono::steady_clock::now();
  run_enduring({"dem", prm.string(), "-o", r.file, "--quiet"}, ranks, (dir / "dem.log").string());
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  { std::ofstream(dir / "key.part") << key.str(); }
  fs::rename(dir / "key.part", dir / "key");
  fs::copy_file(prm, dir / "input.prm", fs::copy_options::overwrite_existing);
  return r;
}

Measurement dashpot_shear_stress(const std::string& file) {
  const RawBlocks r = read_raw_blocks(file, {"S_dashpot", "sample_volume"});
  const std::size_t s = r.offsets[0], bins = r.sizes[0] / 9, v = r.offsets[1];
  return jackknife(r.blocks, [&](const std::vector<double>& x) {
    double xz = 0.0;
    for (std::size_t k = 0; k < bins; ++k) // row-major 3x3 per bin: xz = 2, zx = 6
      xz += 0.5 * (x[s + 9 * k + 2] + x[s + 9 * k + 6]);
    return xz / x[v];
  });
}

Measurement jackknife(const std::vector<std::vector<double>>& blocks,
                      const std::function<double(const std::vector<double>&)>& f) {
  std::vector<double> total(blocks.empty() ? 0 : blocks.front().size(), 0.0);
  for (const auto& b : blocks)
    for (std::size_t i = 0; i < b.size(); ++i)
      total[i] += b[i];
  Measurement m;
  m.value = f(total);
  m.error = dem::stats::jackknife_errors(
      blocks, [&](const std::vector<double>& s) { return std::vector<double>{f(s)}; })[0];
  return m;
}

RawBlocks read_raw_blocks(const std::string& file, const std::vector<std::string>& fields) {
  const h5::File f = h5::File::open_read(file);
  RawBlocks r;
  for (const auto& name : fields) {
    h5::Shape shape;
    const auto v = f.read<double>("age_statistics/raw/" + name, &shape);
    const std::size_t nb = shape.at(0), size = v.size() / nb;
    if (r.blocks.empty())
      r.blocks.resize(nb);
    if (r.blocks.size() != nb)
      throw std::runtime_error(file + ": raw fields with different block counts");
    r.offsets.push_back(r.blocks[0].size());
    r.sizes.push_back(size);
    for (std::size_t b = 0; b < nb; ++b)
      r.blocks[b].insert(r.blocks[b].end(), v.begin() + long(b * size),
                         v.begin() + long((b + 1) * size));
  }
  return r;
}

Series read_dataset(const std::string& file, const std::string& name) {
  const h5::File f = h5::File::open_read(file);
  Series s;
  s.value = f.read<double>("age_statistics/" + name);
  s.error = f.has("age_statistics/" + name + "_error")
                ? f.read<double>("age_statistics/" + name + "_error")
                : std::vector<double>(s.value.size(), 0.0);
  return s;
}

double chi2_z(double chi2, int dof) {
  if (dof <= 0)
    return 0.0;
  const double k = double(dof), v = 2.0 / (9.0 * k);
  return (std::cbrt(chi2 / k) - (1.0 - v)) / std::sqrt(v);
}

LineFit fit_line(const std::vector<double>& x, const std::vector<double>& y,
                 const std::vector<double>& err) {
  double S = 0, Sx = 0, Sy = 0, Sxx = 0, Sxy = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    const double w = 1.0 / (err[i] * err[i]);
    S += w;
    Sx += w * x[i];
    Sy += w * y[i];
    Sxx += w * x[i] * x[i];
    Sxy += w * x[i] * y[i];
  }
  const double D = S * Sxx - Sx * Sx;
  LineFit l;
  l.slope = (S * Sxy - Sx * Sy) / D;
  l.intercept = (Sxx * Sy - Sx * Sxy) / D;
  l.slope_error = std::sqrt(S / D);
  l.intercept_error = std::sqrt(Sxx / D);
  for (std::size_t i = 0; i < x.size(); ++i)
    l.chi2 += std::pow((y[i] - l.intercept - l.slope * x[i]) / err[i], 2);
  l.dof = int(x.size()) - 2;
  return l;
}

bool meets(const Criterion& c, const Measurement& m) {
  if (!std::isfinite(m.value))
    return false;
  if (c.kind == "abs")
    return std::abs(m.value - c.target) <= c.tolerance;
  if (c.kind == "rel")
    return std::abs(m.value - c.target) <= c.tolerance * std::abs(c.target);
  if (c.kind == "max")
    return m.value <= c.target;
  if (c.kind == "min")
    return m.value >= c.target;
  if (c.kind == "sigma")
    return m.error > 0 && std::abs(m.value - c.target) <= c.tolerance * m.error;
  return false;
}

void write_csv(const fs::path& file, const std::string& header,
               const std::vector<std::vector<double>>& rows) {
  std::ofstream o(file);
  o << header << '\n' << std::setprecision(10);
  for (const auto& r : rows) {
    for (std::size_t i = 0; i < r.size(); ++i)
      o << (i ? "," : "") << r[i];
    o << '\n';
  }
}

} // namespace enduring::validation

#include "dem/config.hpp"
#include "dem/contact_law.hpp"

#include <future>

namespace enduring::validation {

SteadyEnsemble steady_ensemble(const CaseContext& ctx, bool linear, bool hertz) {
  const bool quick = ctx.tier == Tier::quick;
  const fs::path in = ctx.case_dir.parent_path() / "02_age_spectra";
  const std::string tier = quick ? "quick" : "paper";
  const int ranks = quick ? 1 : 2;
  auto run = [&](const std::string& model) {
    return shared_dem_run(ctx, "steady_" + model + "_" + tier,
                          in / (tier + (model == "hertz" ? "_hertz" : "") + ".prm"), ranks);
  };
  SteadyEnsemble e;
  auto note = [&](const std::string& model, const SharedRun& r) {
    e.notes.push_back("Shared steady-shear ensemble (" + model + "): " +
                      (r.reused ? std::string("reused from ") + r.file
                                : "ran in " + std::to_string(int(r.seconds)) + " s: " + r.file));
  };
  if (linear && hertz && quick) {
    auto a = std::async(std::launch::async, run, "linear");
    auto b = std::async(std::launch::async, run, "hertz");
    const SharedRun ra = a.get(), rb = b.get();
    e.linear = ra.file;
    e.hertz = rb.file;
    note("linear", ra);
    note("Hertz", rb);
    return e;
  }
  if (linear) {
    const SharedRun r = run("linear");
    e.linear = r.file;
    note("linear", r);
  }
  if (hertz) {
    const SharedRun r = run("hertz");
    e.hertz = r.file;
    note("Hertz", r);
  }
  return e;
}

double linear_collision_time() {
  const dem::ContactConfig c;
  return dem::damped_collision_time(c.kn, 0.5, c.damping);
}

double hertz_collision_time(double v) {
  const dem::ContactConfig c;
  const double m = 0.5, K = c.kn, Re = c.damping;
  // RK4 in the overlap x with x(0) = 0, x'(0) = v; the contact ends when x returns to 0.
  auto acc = [&](double x, double u) {
    return (-K * std::pow(std::max(x, 0.0), 1.5) - Re * u) / m;
  };
  const double h = 1e-7;
  double x = 0, u = v, t = 0;
  while (true) {
    const double k1x = u, k1u = acc(x, u);
    const double k2x = u + 0.5 * h * k1u, k2u = acc(x + 0.5 * h * k1x, u + 0.5 * h * k1u);
    const double k3x = u + 0.5 * h * k2u, k3u = acc(x + 0.5 * h * k2x, u + 0.5 * h * k2u);
    const double k4x = u + h * k3u, k4u = acc(x + h * k3x, u + h * k3u);
    const double xn = x + h / 6 * (k1x + 2 * k2x + 2 * k3x + k4x);
    const double un = u + h / 6 * (k1u + 2 * k2u + 2 * k3u + k4u);
    if (t > 0 && xn <= 0)
      return t + h * x / (x - xn);
    x = xn;
    u = un;
    t += h;
  }
}

} // namespace enduring::validation
