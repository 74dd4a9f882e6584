#include "dem/run/checkpoint.hpp"

#include "common/error.hpp"
#include "common/hdf5.hpp"

#include <filesystem>
#include <sstream>

namespace enduring::dem {

std::string checkpoint_file(const std::string& run_file) {
  return run_file + ".ckpt";
}

namespace {

template <class T> std::vector<std::int64_t> to64(const std::vector<T>& v) {
  return std::vector<std::int64_t>(v.begin(), v.end());
}
template <class T> std::vector<T> from64(const std::vector<std::int64_t>& v) {
  return std::vector<T>(v.begin(), v.end());
}

// The contact states as columns: birth, fn_spring, fn_dashpot, fn_total, spring[3], ft[3],
// branch[3].
constexpr std::size_t state_columns = 13;

} // namespace

void write_checkpoint(const std::string& file, const std::string& resolved,
                      const Simulation::Checkpoint& c, const DriverState& d,
                      const stats::AgeStatistics* statistics,
                      const std::function<void(h5::File&)>& extra) {
  h5::File f = h5::File::create(file);
  f.attr("kind", "enduring dem checkpoint");
  f.attr("resolved", resolved);
  f.attr("steps", static_cast<std::int64_t>(c.steps));
  f.attr("rng_state", c.rng_state);
  const System& s = c.system;
  h5::Location g = f.group("system");
  g.write("position", flatten(s.position));
  g.write("velocity", flatten(s.velocity));
  g.write("spin", flatten(s.spin));
  g.write("radius", s.radius);
  g.write("mass", s.mass);
  g.write("inertia", s.inertia);
  g.attr("box", std::vector<double>{s.box.length.x(), s.box.length.y(), s.box.length.z(),
                                    s.box.le_offset});
  h5::Location t = f.group("contacts");
  t.write("offsets", to64(c.offsets));
  t.write("partners", to64(c.partners));
  t.write("i", to64(c.contact_i));
  t.write("j", to64(c.contact_j));
  std::vector<double> states;
  states.reserve(state_columns * c.contacts.size());
  for (const ContactState& st : c.contacts) {
    states.insert(states.end(), {st.birth_time, st.fn_spring, st.fn_dashpot, st.fn_total});
    for (const Vec3* v : {&st.spring, &st.ft, &st.branch})
      states.insert(states.end(), {v->x(), v->y(), v->z()});
  }
  t.write("states", states);
  h5::Location e = f.group("engine");
  e.write("force", flatten(c.force));
  e.write("torque", flatten(c.torque));
  e.write("peculiar_displacement", flatten(c.peculiar_displacement));
  e.attr("neighbours",
         std::vector<double>{c.neighbours.r_max, c.neighbours.strain_at_build,
                             double(c.neighbours.builds), c.neighbours.height_at_build});
  const auto& y = c.last;
  std::vector<double> moment(9);
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b)
      moment[3 * a + b] = y.moment(a, b);
  e.attr("tally_moment", moment);
  e.attr("tally",
         std::vector<double>{double(y.contacts), y.elastic_normal, y.elastic_tangential,
                             y.dissipated_normal, y.dissipated_tangential, y.dissipated_sliding,
                             y.dissipated_breakage, double(y.formed), double(y.broken)});
  const EnergyLedger& l = c.ledger;
  e.attr("ledger",
         std::vector<double>{l.work_contact, l.work_kinetic, l.work_perturbation,
                             l.dissipated_normal, l.dissipated_tangential, l.dissipated_sliding,
                             l.dissipated_breakage, l.work_barostat});
  e.attr("formed", static_cast<std::int64_t>(c.formed));
  e.attr("broken", static_cast<std::int64_t>(c.broken));
  h5::Location dr = f.group("driver");
  dr.attr("state", std::vector<double>{double(d.next_sample), double(d.next_snapshot),
                                       double(d.next_statistics), double(d.rows),
                                       double(d.snapshots), d.last_time, double(d.last_formed),
                                       double(d.last_broken), double(d.next_state)});
  std::vector<double> vtu_times;
  std::string vtu_names;
  for (const auto& [time, name] : d.vtus) {
    vtu_times.push_back(time);
    vtu_names += name + "\n";
  }
  dr.attr("vtu_times", vtu_times);
  dr.attr("vtu_names", vtu_names);
  if (statistics)
    statistics->write(f, "age_statistics");
  if (extra)
    extra(f);
  f.commit();
}

LoadedCheckpoint read_checkpoint(const std::string& file, const std::string& resolved) {
  if (!std::filesystem::exists(file))
    throw InputError("--restart", file,
                     "needs the checkpoint of an unfinished run, written on "
                     "SIGINT/SIGTERM or every Output/Checkpoint interval");
  if (h5::File::open_read(file).attr_string("resolved") != resolved)
    throw InputError("--restart", file,
                     "was written for other parameters; restart with the case file of that run");
  return read_checkpoint_file(file);
}

LoadedCheckpoint read_checkpoint_file(const std::string& file) {
  const h5::File f = h5::File::open_read(file);
  LoadedCheckpoint out;
  Simulation::Checkpoint& c = out.sim;
  c.steps = std::uint64_t(f.attr_int("steps"));
  c.rng_state = f.attr_string("rng_state");
  const h5::Location g = f.open_group("system");
  System& s = c.system;
  s.position = unflatten(g.read<double>("position"));
  s.velocity = unflatten(g.read<double>("velocity"));
  s.spin = unflatten(g.read<double>("spin"));
  s.radius = g.read<double>("radius");
  s.mass = g.read<double>("mass");
  s.inertia = g.read<double>("inertia");
  const auto box = g.attr_vector("box");
  s.box.length = Vec3(box[0], box[1], box[2]);
  s.box.le_offset = box[3];
  const h5::Location t = f.open_group("contacts");
  c.offsets = from64<ContactTable::Index>(t.read<std::int64_t>("offsets"));
  c.partners = from64<ContactTable::Index>(t.read<std::int64_t>("partners"));
  c.contact_i = from64<ContactTable::Index>(t.read<std::int64_t>("i"));
  c.contact_j = from64<ContactTable::Index>(t.read<std::int64_t>("j"));
  const auto states = t.read<double>("states");
  c.contacts.resize(states.size() / state_columns);
  for (std::size_t k = 0; k < c.contacts.size(); ++k) {
    const double* p = &states[state_columns * k];
    ContactState& st = c.contacts[k];
    st.birth_time = p[0];
    st.fn_spring = p[1];
    st.fn_dashpot = p[2];
    st.fn_total = p[3];
    st.spring = Vec3(p[4], p[5], p[6]);
    st.ft = Vec3(p[7], p[8], p[9]);
    st.branch = Vec3(p[10], p[11], p[12]);
  }
  const h5::Location e = f.open_group("engine");
  c.force = unflatten(e.read<double>("force"));
  c.torque = unflatten(e.read<double>("torque"));
  c.peculiar_displacement = unflatten(e.read<double>("peculiar_displacement"));
  const auto nb = e.attr_vector("neighbours");
  c.neighbours.r_max = nb[0];
  c.neighbours.strain_at_build = nb[1];
  c.neighbours.builds = std::size_t(nb[2]);
  if (nb.size() > 3) // the box height at the build (barostat runs)
    c.neighbours.height_at_build = nb[3];
  const auto m = e.attr_vector("tally_moment");
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b)
      c.last.moment(a, b) = m[3 * a + b];
  const auto y = e.attr_vector("tally");
  c.last.contacts = std::size_t(y[0]);
  c.last.elastic_normal = y[1];
  c.last.elastic_tangential = y[2];
  c.last.dissipated_normal = y[3];
  c.last.dissipated_tangential = y[4];
  c.last.dissipated_sliding = y[5];
  c.last.dissipated_breakage = y[6];
  c.last.formed = std::uint64_t(y[7]);
  c.last.broken = std::uint64_t(y[8]);
  const auto l = e.attr_vector("ledger");
  c.ledger = EnergyLedger{l[0], l[1], l[2], l[3], l[4], l[5], l[6]};
  if (l.size() > 7)
    c.ledger.work_barostat = l[7];
  c.formed = std::uint64_t(e.attr_int("formed"));
  c.broken = std::uint64_t(e.attr_int("broken"));
  const h5::Location dr = f.open_group("driver");
  const auto d = dr.attr_vector("state");
  DriverState& ds = out.driver;
  ds.next_sample = std::uint64_t(d[0]);
  ds.next_snapshot = std::size_t(d[1]);
  ds.next_statistics = std::uint64_t(d[2]);
  ds.rows = std::size_t(d[3]);
  ds.snapshots = std::size_t(d[4]);
  ds.last_time = d[5];
  ds.last_formed = std::uint64_t(d[6]);
  ds.last_broken = std::uint64_t(d[7]);
  ds.next_state = d.size() > 8 ? std::size_t(d[8]) : 0;
  const auto times = dr.attr_vector("vtu_times");
  std::istringstream names(dr.attr_string("vtu_names"));
  for (double time : times) {
    std::string name;
    std::getline(names, name);
    ds.vtus.emplace_back(time, name);
  }
  if (f.has("age_statistics"))
    out.statistics =
        std::make_unique<stats::AgeStatistics>(stats::AgeStatistics::read(f, "age_statistics"));
  return out;
}

} // namespace enduring::dem
