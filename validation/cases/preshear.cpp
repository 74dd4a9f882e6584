#include "validation/cases/preshear.hpp"
#include "validation/cases/support.hpp"

#include "common/hdf5.hpp"
#include "dem/run/ensemble.hpp"
#include "dem/run/state.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace enduring::validation {

namespace {

// The values of `set KEY = a, b, ...` in a .prm file (first occurrence), as numbers.
std::vector<double> prm_list(const std::filesystem::path& file, const std::string& key) {
  std::ifstream in(file);
  std::string line;
  while (std::getline(in, line)) {
    const auto hash = line.find('#');
    if (hash != std::string::npos)
      line.erase(hash);
    std::istringstream ls(line);
    std::string set;
    ls >> set;
    if (set != "set")
      continue;
    std::string rest;
    std::getline(ls, rest);
    const auto eq = rest.find('=');
    if (eq == std::string::npos)
      continue;
    std::string k = rest.substr(0, eq);
    k.erase(k.find_last_not_of(" \t") + 1);
    k.erase(0, k.find_first_not_of(" \t"));
    if (k != key)
      continue;
    std::vector<double> v;
    std::istringstream vs(rest.substr(eq + 1));
    std::string item;
    while (std::getline(vs, item, ','))
      v.push_back(std::stod(item));
    return v;
  }
  return {};
}

} // namespace

Preshear shared_preshear(const CaseContext& ctx) {
  const std::string tier = to_string(ctx.tier);
  const auto prm = ctx.case_dir.parent_path() / "shared" / ("preshear_" + tier + ".prm");
  const std::vector<double> times = prm_list(prm, "State times");
  if (times.empty() || !std::is_sorted(times.begin(), times.end()))
    throw std::runtime_error(prm.string() + ": Output/State times must list increasing times");
  Preshear p;
  // One run per tier, cached and locked like the other shared runs (support.hpp).
  p.run_file = shared_dem_run(ctx, "preshear_" + tier, prm, p.replicas).file;
  p.duration = times.back();
  p.rate = 0.1;
  for (std::size_t k = times.size(); k-- > 0;)
    for (int r = 0; r < p.replicas; ++r) {
      PreshearBranch b;
      b.replica = r;
      b.time = times[k];
      b.file = dem::state_file(dem::replica_file(p.run_file, r), k);
      p.branches.push_back(b);
      p.states.push_back(b.file);
    }
  return p;
}

std::string state_list(const Preshear& p) {
  std::string s;
  for (const auto& f : p.states)
    s += (s.empty() ? "" : ",") + f;
  return s;
}

std::vector<StressSample> branch_history(const Preshear& p, const std::string& branch_run, int b,
                                         double before) {
  const PreshearBranch& br = p.branches.at(std::size_t(b));
  std::vector<StressSample> h;
  for (auto x : read_stress_series(h5::File::open_read(dem::replica_file(p.run_file, br.replica))))
    if (x.time >= br.time - before - 1e-9 && x.time < br.time - 1e-9) {
      x.time -= br.time;
      h.push_back(x);
    }
  for (const auto& x : read_stress_series(h5::File::open_read(dem::replica_file(branch_run, b))))
    h.push_back(x);
  return h;
}

std::vector<StressSample> mean_history(const std::vector<std::vector<StressSample>>& h,
                                       const std::vector<bool>& use) {
  // Align at the branch moment t = 0: the last `nb` samples before it and the first `na` from it.
  std::size_t nb = SIZE_MAX, na = SIZE_MAX;
  std::vector<std::size_t> first(h.size());
  for (std::size_t b = 0; b < h.size(); ++b) {
    first[b] = std::size_t(std::find_if(h[b].begin(), h[b].end(),
                                        [](const StressSample& x) { return x.time >= -1e-9; }) -
                           h[b].begin());
    nb = std::min(nb, first[b]);
    na = std::min(na, h[b].size() - first[b]);
  }
  std::vector<StressSample> m;
  if (h.empty())
    return m;
  int n = 0;
  for (std::size_t b = 0; b < h.size(); ++b)
    n += use.empty() || use[b];
  for (std::size_t i = 0; i < nb + na; ++i) {
    StressSample s;
    s.time = h[0][first[0] - nb + i].time;
    for (std::size_t b = 0; b < h.size(); ++b)
      if (use.empty() || use[b]) {
        const StressSample& x = h[b][first[b] - nb + i];
        s.contact += x.contact / n;
        s.kinetic += x.kinetic / n;
      }
    m.push_back(s);
  }
  return m;
}

Measurement branch_jackknife(int n, const std::function<double(const std::vector<bool>&)>& f) {
  Measurement m;
  m.value = f(std::vector<bool>(std::size_t(n), true));
  if (n < 2)
    return m;
  std::vector<double> v;
  double mean = 0.0;
  for (int b = 0; b < n; ++b) {
    std::vector<bool> use(std::size_t(n), true);
    use[std::size_t(b)] = false;
    v.push_back(f(use));
    mean += v.back() / n;
  }
  double ss = 0.0;
  for (double x : v)
    ss += (x - mean) * (x - mean);
  m.error = std::sqrt(double(n - 1) / n * ss);
  return m;
}

} // namespace enduring::validation
