#include "dem/run/run_file.hpp"

#include "common/version.hpp"

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>

namespace enduring::dem {

const std::vector<std::string>& series_names() {
  static const std::vector<std::string> names = {"time",
                                                 "strain",
                                                 "shear_rate",
                                                 "pressure",
                                                 "coordination",
                                                 "contacts",
                                                 "formation_rate",
                                                 "breakage_rate",
                                                 "kinetic_translational",
                                                 "kinetic_rotational",
                                                 "elastic_normal",
                                                 "elastic_tangential",
                                                 "work",
                                                 "dissipated_normal",
                                                 "dissipated_tangential",
                                                 "dissipated_sliding",
                                                 "dissipated_breakage"};
  return names;
}

RunFileWriter::RunFileWriter(const std::string& path, const std::string& resolved,
                             const Simulation& sim)
    : file_(h5::File::create(path)) {
  file_.attr("program", "enduring dem");
  file_.attr("version", version());
  file_.attr("git_sha", git_sha());
  file_.group("parameters").attr("resolved", resolved);
  const Config& c = sim.config();
  const System& s = sim.system();
  h5::Location k = file_.group("constants");
  k.attr("particles", static_cast<std::int64_t>(s.size()));
  k.attr("volume_fraction", s.volume_fraction());
  k.attr("box_length", std::vector<double>{s.box.length.x(), s.box.length.y(), s.box.length.z()});
  k.attr("volume", s.box.volume());
  k.attr("dt", c.dt);
  k.attr("kn", c.contact.kn);
  k.attr("exponent", c.contact.exponent);
  k.attr("damping", c.contact.damping);
  k.attr("kt_ratio", c.contact.kt_ratio);
  k.attr("mu", c.contact.mu);
  k.attr("skin", c.skin);
  k.attr("threads", static_cast<std::int64_t>(c.threads));
  k.attr("schedule", c.shear.to_string());
  stress_ = std::make_unique<StressSeriesWriter>(file_, "nondimensional (m = R = 1)");
  h5::Location g = file_.group("series");
  g.attr("rates", "formation_rate and breakage_rate: contacts formed (broken) per particle per "
                  "unit time over the interval since the previous sample, 2 x events / (N dt)");
  g.attr("energies", "work: integral of V gamma_dot sigma_xz plus the kicks' kinetic energy and "
                     "the barostat's integral of V eps_dot_z sigma_zz; dissipated_*: accumulated "
                     "since t = 0; kinetic energies use peculiar velocities");
  for (const auto& n : series_names())
    series_.emplace(n, g.series(n, {}));
  dashpot_ = std::make_unique<h5::Series>(g.series("sigma_contact_dashpot", {3, 3}));
  g.attr("sigma_contact_dashpot",
         "the normal dashpots' part of stress/contact (Eq. 8 second term; with tension "
         "forbidden it includes the clipped force), row-major 3x3 per sample; the "
         "tangential dashpot (off by default) is not split off");
  last_time_ = sim.time();
}

RunFileWriter::RunFileWriter(const std::string& path, std::size_t rows, std::size_t snapshots,
                             double last_time, std::uint64_t last_formed, std::uint64_t last_broken)
    : file_(h5::File::reopen_part(path)), rows_(rows), snapshots_(snapshots), last_time_(last_time),
      last_formed_(last_formed), last_broken_(last_broken) {
  stress_ = std::make_unique<StressSeriesWriter>(StressSeriesWriter::reopen(file_));
  stress_->truncate(rows);
  h5::Location g = file_.open_group("series");
  for (const auto& n : series_names()) {
    h5::Series s = g.reopen_series(n);
    s.truncate(rows);
    series_.emplace(n, std::move(s));
  }
  if (g.has("sigma_contact_dashpot")) { // absent in files written before it existed
    dashpot_ = std::make_unique<h5::Series>(g.reopen_series("sigma_contact_dashpot"));
    dashpot_->truncate(rows);
  }
  for (std::size_t k = snapshots;; ++k) {
    char name[32];
    std::snprintf(name, sizeof name, "snapshots/%04zu", k);
    if (!file_.has(name))
      break;
    file_.remove(name);
  }
  file_.remove("age_statistics");
}

void RunFileWriter::sample(const Simulation& sim) {
  const Observables o = sim.observables();
  const double interval = o.time - last_time_;
  const double n = static_cast<double>(o.particles);
  const double formed =
      rows_ == 0 || interval <= 0 ? 0.0 : 2.0 * double(o.formed - last_formed_) / (n * interval);
  const double broken =
      rows_ == 0 || interval <= 0 ? 0.0 : 2.0 * double(o.broken - last_broken_) / (n * interval);
  const std::map<std::string, double> row = {
      {"time", o.time},
      {"strain", o.strain},
      {"shear_rate", o.shear_rate},
      {"pressure", o.stress.pressure()},
      {"coordination", o.coordination},
      {"contacts", double(o.contacts)},
      {"formation_rate", formed},
      {"breakage_rate", broken},
      {"kinetic_translational", o.kinetic_translational},
      {"kinetic_rotational", o.kinetic_rotational},
      {"elastic_normal", o.elastic_normal},
      {"elastic_tangential", o.elastic_tangential},
      {"work", o.ledger.work()},
      {"dissipated_normal", o.ledger.dissipated_normal},
      {"dissipated_tangential", o.ledger.dissipated_tangential},
      {"dissipated_sliding", o.ledger.dissipated_sliding},
      {"dissipated_breakage", o.ledger.dissipated_breakage}};
  for (auto& [name, s] : series_)
    s.append(&row.at(name));
  stress_->append(o.stress);
  if (dashpot_) {
    double d[9];
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j)
        d[3 * i + j] = o.contact_dashpot(i, j);
    dashpot_->append(d);
  }
  last_time_ = o.time;
  last_formed_ = o.formed;
  last_broken_ = o.broken;
  ++rows_;
}

namespace {
struct SnapshotGather : ContactObserver {
  std::vector<std::int64_t> pairs;
  std::vector<double> birth, force, branch, fn_spring, fn_dashpot;
  void sample(const ContactSample& c) override {
    pairs.push_back(std::int64_t(c.i));
    pairs.push_back(std::int64_t(c.j));
    birth.push_back(c.birth_time);
    for (int d = 0; d < 3; ++d) {
      force.push_back(c.force[d]);
      branch.push_back(c.branch[d]);
    }
    fn_spring.push_back(c.fn_spring);
    fn_dashpot.push_back(c.fn_dashpot);
  }
};
} // namespace

void RunFileWriter::snapshot(const Simulation& sim) {
  char name[32];
  std::snprintf(name, sizeof name, "snapshots/%04zu", snapshots_++);
  h5::Location g = file_.group(name);
  const System& s = sim.system();
  const hsize_t n = s.size();
  g.attr("time", sim.time());
  g.attr("strain", sim.strain());
  g.attr("le_offset", s.box.le_offset);
  g.write("position", flatten(s.position), {n, 3});
  g.write("velocity", flatten(s.velocity), {n, 3});
  g.write("spin", flatten(s.spin), {n, 3});
  g.write("radius", s.radius);
  g.write("mass", s.mass);
  SnapshotGather c;
  sim.sample_contacts(c);
  const hsize_t m = c.birth.size();
  g.write("contact_pairs", c.pairs, {m, 2});
  g.write("contact_birth_time", c.birth);
  g.write("contact_force", c.force, {m, 3});
  g.write("contact_branch", c.branch, {m, 3});
  g.write("contact_fn_spring", c.fn_spring);
  g.write("contact_fn_dashpot", c.fn_dashpot);
  g.attr("description", "contact_force: force on pairs[:,0] from pairs[:,1]; contact_branch: "
                        "x_j - x_i (Lees-Edwards minimum image); velocities are peculiar");
  file_.flush();
}

void export_series_csv(const std::string& run_file, const std::string& csv_file) {
  h5::File f = h5::File::open_read(run_file);
  std::map<std::string, std::vector<double>> cols;
  for (const auto& n : series_names())
    cols[n] = f.read<double>("series/" + n);
  const auto stress = read_stress_series(f);
  const bool dashpot = f.has("series/sigma_contact_dashpot");
  const std::vector<double> sd =
      dashpot ? f.read<double>("series/sigma_contact_dashpot") : std::vector<double>{};
  const std::string part = csv_file + ".part";
  {
    std::ofstream o(part);
    o << std::setprecision(12);
    for (const auto& n : series_names())
      o << n << ',';
    const char* c = "xyz";
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j)
        o << "sigma_contact_" << c[i] << c[j] << ',';
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j)
        o << "sigma_kinetic_" << c[i] << c[j] << (i == 2 && j == 2 && !dashpot ? "\n" : ",");
    for (int i = 0; dashpot && i < 3; ++i)
      for (int j = 0; j < 3; ++j)
        o << "sigma_contact_dashpot_" << c[i] << c[j] << (i == 2 && j == 2 ? "\n" : ",");
    for (std::size_t r = 0; r < stress.size(); ++r) {
      for (const auto& n : series_names())
        o << cols[n][r] << ',';
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
          o << stress[r].contact(i, j) << ',';
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
          o << stress[r].kinetic(i, j) << (i == 2 && j == 2 && !dashpot ? "\n" : ",");
      for (int k = 0; dashpot && k < 9; ++k)
        o << sd[9 * r + std::size_t(k)] << (k == 8 ? "\n" : ",");
    }
  }
  std::filesystem::rename(part, csv_file);
}

} // namespace enduring::dem
