#include "validation/cases/support.hpp"

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <stdexcept>

namespace enduring::validation {

void run_enduring(const std::vector<std::string>& args, int ranks, const std::string& log) {
  const std::string self = std::filesystem::read_symlink("/proc/self/exe").string();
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

} // namespace enduring::validation
