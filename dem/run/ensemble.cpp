#include "dem/run/ensemble.hpp"

#include "common/error.hpp"
#include "common/hdf5.hpp"
#include "common/stress.hpp"
#include "common/version.hpp"
#include "dem/run/run_file.hpp"
#include "dem/stats/age_statistics.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>

namespace enduring::dem {

std::string replica_file(const std::string& out, int replica) {
  std::filesystem::path p(out);
  const std::string name =
      p.stem().string() + ".replica" + std::to_string(replica) + p.extension().string();
  return (p.parent_path() / name).string();
}

namespace {

/// Mean and standard error over replicas, element by element.
void mean_sem(const std::vector<std::vector<double>>& x, std::vector<double>& mean,
              std::vector<double>& sem) {
  const std::size_t r = x.size(), n = x.front().size();
  mean.assign(n, 0.0);
  sem.assign(n, 0.0);
  for (const auto& v : x)
    for (std::size_t i = 0; i < n; ++i)
      mean[i] += v[i] / double(r);
  if (r < 2)
    return;
  for (const auto& v : x)
    for (std::size_t i = 0; i < n; ++i)
      sem[i] += (v[i] - mean[i]) * (v[i] - mean[i]);
  for (auto& s : sem)
    s = std::sqrt(s / double(r - 1) / double(r));
}

} // namespace

void merge_replicas(const std::vector<std::string>& replicas, const std::string& out) {
  if (replicas.empty())
    throw InputError("replicas", "", "at least one replica run file");
  std::vector<h5::File> files;
  for (const auto& r : replicas)
    files.push_back(h5::File::open_read(r));
  const std::string schedule = files[0].open_group("constants").attr_string("schedule");
  const auto particles = files[0].open_group("constants").attr_int("particles");
  const auto time0 = files[0].read<double>("series/time");
  for (std::size_t k = 1; k < files.size(); ++k) {
    const auto c = files[k].open_group("constants");
    if (c.attr_string("schedule") != schedule || c.attr_int("particles") != particles ||
        files[k].read<double>("series/time") != time0)
      throw InputError("replica", replicas[k],
                       "replicas must share the schedule, the particle count and the sample times "
                       "of " +
                           replicas[0]);
  }
  h5::File merged = h5::File::create(out);
  merged.attr("program", "enduring dem (ensemble)");
  merged.attr("version", version());
  merged.attr("git_sha", git_sha());
  merged.group("parameters")
      .attr("resolved", files[0].open_group("parameters").attr_string("resolved"));
  h5::Location e = merged.group("ensemble");
  e.attr("replicas", static_cast<std::int64_t>(files.size()));
  std::string names;
  for (const auto& r : replicas)
    names += (names.empty() ? "" : "\n") + std::filesystem::path(r).filename().string();
  e.attr("files", names);
  e.attr("description", "series and stress are replica means; series_sem and stress_sem their "
                        "standard errors, sample standard deviation / sqrt(replicas)");
  h5::Location consts = merged.group("constants");
  consts.attr("particles", particles);
  consts.attr("schedule", schedule);
  consts.attr("dt", files[0].open_group("constants").attr_double("dt"));
  consts.attr("volume", files[0].open_group("constants").attr_double("volume"));

  std::vector<double> mean, sem;
  for (const auto& name : series_names()) {
    std::vector<std::vector<double>> x;
    for (const auto& f : files)
      x.push_back(f.read<double>("series/" + name));
    mean_sem(x, mean, sem);
    merged.write("series/" + name, mean);
    merged.write("series_sem/" + name, sem);
  }
  if (std::all_of(files.begin(), files.end(),
                  [](const h5::File& f) { return f.has("series/sigma_contact_dashpot"); })) {
    std::vector<std::vector<double>> x;
    for (const auto& f : files)
      x.push_back(f.read<double>("series/sigma_contact_dashpot"));
    mean_sem(x, mean, sem);
    const hsize_t n = time0.size();
    merged.write("series/sigma_contact_dashpot", mean, {n, 3, 3});
    merged.write("series_sem/sigma_contact_dashpot", sem, {n, 3, 3});
  }
  merged.write("stress/time", time0);
  merged.write("stress_sem/time", time0);
  for (const char* part : {"contact", "kinetic"}) {
    std::vector<std::vector<double>> x;
    for (const auto& f : files)
      x.push_back(f.read<double>(std::string("stress/") + part));
    mean_sem(x, mean, sem);
    const hsize_t n = time0.size();
    merged.write(std::string("stress/") + part, mean, {n, 3, 3});
    merged.write(std::string("stress_sem/") + part, sem, {n, 3, 3});
  }
  // The age statistics merge raw sums block by block (the same as one accumulator of all).
  if (files[0].has("age_statistics")) {
    stats::AgeStatistics all = stats::AgeStatistics::read(files[0]);
    for (std::size_t k = 1; k < files.size(); ++k)
      all.merge(stats::AgeStatistics::read(files[k]));
    all.write(merged);
  }
  merged.open_group("stress").attr("sign_convention", stress_sign_convention);
  merged.open_group("stress").attr("units", "nondimensional (m = R = 1)");
  merged.commit();
}

} // namespace enduring::dem
