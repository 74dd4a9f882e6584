#include "validation/cases/preshear.hpp"
#include "validation/cases/support.hpp"

#include "common/version.hpp"
#include "dem/run/checkpoint.hpp"
#include "dem/run/ensemble.hpp"
#include "dem/run/state.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace fs = std::filesystem;

namespace enduring::validation {

namespace {

std::string read_text(const fs::path& p) {
  std::ifstream in(p);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

/// An exclusive lock on a file for the lifetime of the object.
class Lock {
public:
  explicit Lock(const fs::path& p) : fd_(::open(p.c_str(), O_CREAT | O_RDWR, 0644)) {
    if (fd_ < 0 || ::flock(fd_, LOCK_EX) != 0)
      throw std::runtime_error("cannot lock " + p.string());
  }
  ~Lock() {
    ::flock(fd_, LOCK_UN);
    ::close(fd_);
  }
  Lock(const Lock&) = delete;
  Lock& operator=(const Lock&) = delete;

private:
  int fd_;
};

} // namespace

Preshear shared_preshear(const CaseContext& ctx) {
  const std::string tier = to_string(ctx.tier);
  const fs::path prm = ctx.case_dir.parent_path() / "shared" / ("preshear_" + tier + ".prm");
  const fs::path dir = ctx.work_dir.parent_path() / "shared" / ("preshear_" + tier);
  fs::create_directories(dir);
  Preshear p;
  p.run_file = (dir / "preshear.h5").string();
  for (int r = 0; r < p.replicas; ++r)
    p.states.push_back(dem::state_file(dem::replica_file(p.run_file, r), 0));
  p.duration = ctx.tier == Tier::quick ? 30.0 : 300.0;
  p.rate = 0.1;

  const Lock lock(dir / "lock");
  // Reused while the input, the tier and the code are the same: the git SHA, and for a tree
  // with uncommitted changes also the program file's time stamp (a rebuild invalidates it).
  std::string key = read_text(prm) + "\n" + tier + "\n" + git_sha();
  if (std::string(git_sha()).find("dirty") != std::string::npos)
    key += "\n" +
           std::to_string(
               fs::last_write_time(fs::read_symlink("/proc/self/exe")).time_since_epoch().count());
  bool fresh = fs::exists(dir / "key") && read_text(dir / "key") == key;
  for (const auto& s : p.states)
    fresh = fresh && fs::exists(s);
  if (!fresh) {
    fs::remove(dir / "key");
    for (int r = 0; r < p.replicas; ++r) // an interrupted earlier attempt: start again
      fs::remove(dem::checkpoint_file(dem::replica_file(p.run_file, r)));
    run_enduring({"dem", prm.string(), "-o", p.run_file, "--quiet"}, p.replicas,
                 (dir / "dem.log").string());
    std::ofstream(dir / "key") << key;
  }
  return p;
}

std::string state_list(const Preshear& p) {
  std::string s;
  for (const auto& f : p.states)
    s += (s.empty() ? "" : ",") + f;
  return s;
}

} // namespace enduring::validation
