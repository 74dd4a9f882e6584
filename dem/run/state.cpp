#include "dem/run/state.hpp"

#include "common/error.hpp"

#include <filesystem>
#include <random>
#include <sstream>

namespace enduring::dem {

namespace {

const char* const contact_keys[] = {"Contact/Kn",
                                    "Contact/Normal model",
                                    "Contact/Damping",
                                    "Contact/Forbid tension",
                                    "Contact/Kt ratio",
                                    "Contact/Friction",
                                    "Contact/Tangential damping",
                                    "Negative control/Flip dashpot sign"};

std::vector<double> contact_vector(const ContactConfig& c) {
  return {c.kn, c.exponent,           c.damping,     double(c.forbid_tension), c.kt_ratio,
          c.mu, c.tangential_damping, c.dashpot_sign};
}

std::string str(double v) {
  std::ostringstream o;
  o.precision(17);
  o << v;
  return o.str();
}

} // namespace

std::string state_file(const std::string& run_file, std::size_t k) {
  std::filesystem::path p(run_file);
  const std::string stem = p.extension() == ".h5" ? p.stem().string() : p.filename().string();
  return (p.parent_path() / (stem + ".state" + std::to_string(k) + ".h5")).string();
}

void write_state(const std::string& file, const std::string& resolved, const Simulation& sim,
                 const ContactConfig& contact) {
  write_checkpoint(file, resolved, sim.checkpoint(), DriverState{}, nullptr, [&](h5::File& f) {
    f.attr("state_time", sim.time());
    f.attr("state_strain", sim.strain());
    f.attr("state_contact_model", contact_vector(contact));
  });
}

BranchState read_state(const std::string& file, const ContactConfig& contact, std::uint64_t seed) {
  const char* key = "Particles/State file";
  {
    const h5::File f = h5::File::open_read(file);
    if (!f.has_attr("state_time"))
      throw InputError(key, file, "a state written by Output/State times (NAME.stateK.h5)");
    const std::vector<double> theirs = f.attr_vector("state_contact_model"),
                              ours = contact_vector(contact);
    for (std::size_t i = 0; i < ours.size() && i < theirs.size(); ++i)
      if (theirs[i] != ours[i])
        throw InputError(key, file,
                         std::string("a state of the same contact model: it has ") +
                             contact_keys[i] + " = " + str(theirs[i]) + ", this run " +
                             str(ours[i]));
  }
  LoadedCheckpoint loaded = read_checkpoint_file(file);
  const h5::File f = h5::File::open_read(file);
  BranchState b;
  b.time = f.attr_double("state_time");
  b.strain = f.attr_double("state_strain");
  b.checkpoint = std::move(loaded.sim);
  Simulation::Checkpoint& c = b.checkpoint;
  // The state's moment becomes t = 0: ages (t - birth) are kept, the counters and the energy
  // ledger of the new run start from zero, and the kicks get this run's seed.
  c.steps = 0;
  for (ContactState& s : c.contacts)
    s.birth_time -= b.time;
  c.ledger = EnergyLedger{};
  c.formed = c.broken = 0;
  c.last.formed = c.last.broken = 0;
  std::ostringstream rng;
  rng << std::mt19937_64(seed);
  c.rng_state = rng.str();
  return b;
}

} // namespace enduring::dem
