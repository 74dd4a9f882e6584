// The DEM engine: spheres with the paper's contact model (Eq. 8 normal force, tangential spring
// with Coulomb slip) under homogeneous simple shear, mean velocity gamma_dot(t) z e_x.
//
// Design note
// -----------
// Equations of motion (SLLOD, peculiar velocities u, lab spins omega):
//   dx/dt = u + gamma_dot z e_x,   m du/dt = F - m gamma_dot u_z e_x,   I domega/dt = T,
// in a periodic cube centred on the origin with Lees–Edwards images across z (offset L_z times
// the accumulated strain, from the schedule's exact integral). Every pair uses the lab-frame
// relative velocity u_b - u_a + gamma_dot dz e_x (dz from the Lees–Edwards minimum image).
//
// One step (Simulation::step) is the sequence
//   (barostat)     eps_dot_z from sigma_zz now, if Config::barostat is on
//   kick_drift     one fused pass: (the last step's second half kick, see below)
//                  u += dt/2 (F/m - gamma_dot u_z e_x), omega += dt/2 T/I;
//                  x += u dt + z_mid (strain(t+dt) - strain(t)) e_x, (z *= exp(eps_dot_z dt)),
//                  wrap; the velocities predicted for t + dt; the pair loop's particle data;
//                  force buffer 0 cleared
//   update_neighbours  rebuild the Verlet list if a pair may have come into contact
//   compute_forces the pair loop: contact laws, contact table, tallies, events. Springs grow
//                  with the half-step velocities (as the positions do); dashpots use
//                  velocities predicted for the evaluation time, u + dt/2 F_old/m, so that
//                  damping and its dissipation are second order in dt
//   (kick)         second half kick, deferred: see below
//   perturb        random kicks, during perturb segments of the schedule only
//   notify_observers   formation/breakage events to the ContactObservers
//
// The deferred second half kick. Between steps the half-step velocities and spins live in the
// pair loop's records (kernel::Hot u, w) and the forces in the per-thread buffers; the second
// half kick (which first sums the per-thread force buffers) is done by the next step's
// kick_drift in the same particle pass, with the same arithmetic as separate passes (so a run
// is bitwise the one with a separate kick: one particle pass and one thread-pool dispatch per
// step fewer). Whatever reads or sets the velocities, spins or forces between steps (system(),
// observables(), checkpoint(), force(), set_velocity(), the barostat, perturb segments) first
// calls sync(), which does the kick into System (the next step then starts from System).
//
// Data layout: System holds structure-of-arrays particle data indexed by particle id (never
// reordered; its velocities and spins are current only after sync()). The pair loop reads
// positions and radii from System and a per-particle record of two cache lines (kernel::Hot:
// half-step and predicted velocities and spins, radius, inverse radius, mass and moment of
// inertia) written by kick_drift; forces and torques go to
// per-thread kernel::Acc records (each padded to four doubles). ContactTable is the Verlet list
// in CSR form (pairs i < j, partners sorted; Simulation keeps the first particle of each pair
// too) with a slot per pair pointing to the contact history (StoredContact, 64 bytes: spring,
// dashpot force, branch, birth time) in per-thread pools that grow by blocks and stay in place
// across rebuilds. The pair loop scans the pairs of its thread in order (minimum image,
// overlap test; four at a time with AVX2, eight with AVX-512), collects the touching ones of a
// chunk into a buffer (opening and closing contacts on the way), and evaluates each chunk with the
// contact kernel (pair_kernel.hpp: four contacts per AVX2 operation in structure-of-arrays
// registers, the remainder and the portable build one at a time; the tangential spring carried
// without trigonometry, carry_spring_tan; eight contacts per operation with AVX-512, the same lane
// arithmetic). On x86-64 processors with AVX2 and FMA these run in copies compiled for them (chosen
// at start-up with __builtin_cpu_supports; bitwise reproducible on a given machine; the portable
// path agrees to round-off, tests/dem Kernel.*). With n threads the pairs are split into n
// contiguous ranges of i of about equal pair counts (the particle passes into n equal ranges);
// each thread writes forces and torques into its own buffer, and the buffers are summed in thread
// order, so a run is bitwise reproducible for a given thread count (and continues bit-identically
// from a Checkpoint). Events are collected per thread and delivered in order of (i, j), which
// does not depend on the thread count. The full contact moment and the elastic energies are
// summed from the stored contacts when observables() asks; the loop sums only the xz and zz
// moments the ledger and the barostat need every step.
//
// Torques use the contact point at the middle of the overlap, arm R_a - Delta/2 from a and
// R_b - Delta/2 from b: both particles see the force at the same point, so the total (orbital
// plus spin) angular momentum is conserved exactly by the pair forces and, because velocity
// Verlet's kicks and drifts each conserve it, to round-off by the integrator (without shear;
// the SLLOD term and the box break it). Torque arms R_a, R_b would instead change L at a rate
// (Delta/2) n x f_t per contact.
#pragma once

#include "dem/config.hpp"
#include "dem/contact_law.hpp"
#include "dem/contact_table.hpp"
#include "dem/neighbour.hpp"
#include "dem/observers.hpp"
#include "dem/pair_kernel.hpp"
#include "dem/system.hpp"
#include "dem/thread_pool.hpp"

#include <cstdint>
#include <memory>
#include <optional>
#include <random>
#include <string>
#include <utility>
#include <vector>

namespace enduring::dem {

class Simulation {
public:
  /// Sums over the contacts of one force evaluation.
  struct Tally {
    Mat3 moment = Mat3::Zero(); ///< sum f_{a<-b} (x) (x_b - x_a)
    /// The normal dashpot's part of `moment` (Eq. 8 second term, and the clipped part when
    /// tension is forbidden); filled by contact_sums() only, not by the pair loop.
    Mat3 dashpot_moment = Mat3::Zero();
    std::size_t contacts = 0;
    double elastic_normal = 0.0, elastic_tangential = 0.0;
    double dissipated_normal = 0.0, dissipated_tangential = 0.0, dissipated_sliding = 0.0,
           dissipated_breakage = 0.0;
    std::uint64_t formed = 0, broken = 0;
    void add(const Tally& o);
  };

  /// Everything a run needs to continue bit-identically (same configuration and thread
  /// count), taken between steps. The run module writes it to HDF5.
  struct Checkpoint {
    std::uint64_t steps = 0;
    System system;
    std::vector<ContactTable::Index> offsets, partners; ///< the Verlet list
    std::vector<ContactTable::Index> contact_i, contact_j;
    std::vector<ContactState> contacts; ///< contact (contact_i[k], contact_j[k])
    std::vector<Vec3> force, torque, peculiar_displacement;
    NeighbourSearch::State neighbours;
    Tally last;
    EnergyLedger ledger;
    std::uint64_t formed = 0, broken = 0;
    std::string rng_state; ///< the kicks' generator (std::mt19937_64 text form)
  };

  /// Validates the configuration, wraps the particles into the box, builds the neighbour list
  /// and evaluates the forces at t = 0 (contacts overlapping at t = 0 are born at t = 0).
  Simulation(Config config, System system);

  /// Continues a run from a checkpoint; `config` must be the configuration it ran with.
  Simulation(Config config, const Checkpoint& checkpoint);
  Checkpoint checkpoint() const;

  /// One velocity-Verlet step of length dt.
  void step();
  /// Steps until time() reaches t (within a millionth of a step).
  void advance_to(double t);

  double time() const { return double(steps_) * config_.dt; }
  std::uint64_t steps() const { return steps_; }
  double shear_rate() const { return shear_rate_at(time()); }
  double strain() const { return strain_at(time()); }

  const Config& config() const { return config_; }
  /// The particles now (velocities and spins synchronised: sync()).
  const System& system() const {
    sync();
    return system_;
  }
  const ContactTable& contacts() const { return table_; }
  const NeighbourSearch& neighbours() const { return search_; }
  /// Force and torque on particle i at the last evaluation.
  const Vec3& force(std::size_t i) const {
    sync();
    return acc_[0][i].f;
  }
  const Vec3& torque(std::size_t i) const {
    sync();
    return acc_[0][i].t;
  }
  /// Evaluate contacts with the portable kernel even where AVX2 is available (tests compare
  /// the two; true restores the default).
  void allow_simd(bool on);
  /// Evaluate contacts four at a time (AVX2) even where the eight-lane AVX-512 kernel is
  /// available (tests compare the two; true restores the default).
  void allow_avx512(bool on);
  /// Run kick_drift's particle pass in scalar code even where AVX2 is available (tests compare
  /// the two, which are bitwise equal; true restores the default).
  void allow_simd_particle_pass(bool on);

  /// Perturbations between steps (random kicks, prescribed motions in tests): set the
  /// peculiar velocity or the spin of particle i (not booked in the energy ledger). Positions
  /// change only through step().
  void set_velocity(std::size_t i, const Vec3& u) {
    sync();
    system_.velocity.at(i) = u;
  }
  void set_spin(std::size_t i, const Vec3& omega) {
    sync();
    system_.spin.at(i) = omega;
  }

  Observables observables() const;
  /// The contact of particles i and j (either order) at the last evaluation, if they touch.
  std::optional<ContactState> contact_state(std::size_t i, std::size_t j) const;
  /// Calls observer.sample for every current contact, in order of (i, j).
  void sample_contacts(ContactObserver& observer) const;
  /// Registers an observer for formation/breakage events (not owned; must outlive the run).
  void add_observer(ContactObserver& observer) { observers_.push_back(&observer); }

private:
  struct Event {
    bool formed;
    ContactTable::Index i, j;
    double birth_time, time;
    ContactSample last; ///< a break: the contact at its last evaluation in contact
  };

  /// Per-thread sums of the particle passes.
  struct alignas(64) Partial {
    double work = 0.0, max2 = 0.0, work_z = 0.0; ///< work_z: the barostat's SLLOD term
    double work_kick = 0.0; ///< the deferred half kick's SLLOD work (added before `work`)
  };

  /// The full state of contact (i < j) from what the table keeps.
  ContactState full_state(std::size_t i, std::size_t j, const StoredContact& st,
                          const Vec3* ft) const;
  /// The observers' view of contact (i, j) from its stored state.
  ContactSample last_sample(std::size_t i, std::size_t j, const StoredContact& st,
                            const Vec3* ft) const;
  void kick_drift();
  /// The deferred second half kick into System, if one is pending (see the design note). Const
  /// because the state it completes is the one the const accessors describe.
  void sync() const {
    if (kick_pending_)
      const_cast<Simulation*>(this)->kick();
  }
  void kick();
  void update_neighbours();
  void compute_forces(bool accumulate);
  void perturb();
  void notify_observers();

  void rebuild_list();
  void allocate_buffers();
  void fill_hot();
  /// Sizes the touch buffers and fills pair_first_ for the current pair list.
  void size_touch_buffers();
  /// Radii, masses and moments of inertia (and their inverses) into the pair loop's records.
  void set_particle_constants();
  template <bool Dashpot, bool Simd>
  ENDURING_DEM_INLINE void pair_loop(unsigned thread, const kernel::Params& p);
#if ENDURING_DEM_X86
  __attribute__((target("avx2,fma"))) void pair_loop_avx2(unsigned thread, const kernel::Params& p,
                                                          bool dashpot);
  static bool cpu_has_avx2() {
    return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  }
  static bool cpu_has_avx512() {
    return cpu_has_avx2() && __builtin_cpu_supports("avx512f") &&
           __builtin_cpu_supports("avx512dq") && __builtin_cpu_supports("avx512vl");
  }
  bool avx2_ = cpu_has_avx2();
  bool avx512_ = cpu_has_avx512();
  bool avx2_particles_ = __builtin_cpu_supports("avx2"); ///< kick_drift_avx2 (no FMA)
#endif
  double barostat_rate() const;
  double shear_rate_at(double t) const;
  double strain_at(double t) const;
  /// The last evaluation's tally with the full moment and the elastic energies, summed over
  /// the stored contact states in order of (i, j) (the pair loop sums only what each step
  /// needs).
  Tally contact_sums() const;

  Config config_;
  System system_;
  NormalLaw normal_;
  TangentialLaw tangential_;
  NeighbourSearch search_;
  ContactTable table_;
  std::unique_ptr<ThreadPool> pool_;

  std::uint64_t steps_ = 0;
  /// The last step's second half kick is not yet done: System's velocities and spins are stale,
  /// the half-step ones are in hot_ (u, w) and the forces in the per-thread buffers.
  bool kick_pending_ = false;
  double strain_rate_z_ = 0.0;                ///< the barostat's eps_dot_z during the current step
  std::vector<std::vector<kernel::Acc>> acc_; ///< forces and torques per thread; [0]: the sum
  std::vector<kernel::Acc*> acc_ptr_;         ///< acc_[t].data()
  std::vector<Tally> tallies_;
  std::vector<std::vector<Event>> events_;
  std::vector<kernel::Hot> hot_;
  std::vector<ContactTable::Index> spare_offsets_, spare_partners_; ///< the next list's storage
  /// Per thread: the touching pairs of a chunk of particles (chunk + the longest list).
  std::vector<std::vector<kernel::Touch>> touch_;
  static constexpr std::size_t touch_chunk_ = 256;
  std::vector<std::uint32_t> pair_first_;   ///< the first particle i of pair k of the list
  std::vector<Vec3> peculiar_displacement_; ///< since the last list build
  double max_peculiar_ = 0.0;               ///< largest |peculiar_displacement_|
  std::vector<Partial> partial_;            ///< per-thread partial sums, added in order
  Tally last_; ///< the last evaluation, summed over threads (moment: xz and zz only)
  EnergyLedger ledger_;
  std::uint64_t formed_ = 0, broken_ = 0;
  std::vector<Event> pending_;
  bool initial_evaluation_ = false;
  std::vector<std::pair<ContactTable::Index, ContactTable::Index>> initial_formed_; ///< at t = 0
  std::vector<ContactObserver*> observers_;
  std::mt19937_64 rng_; ///< random kicks
};

} // namespace enduring::dem
