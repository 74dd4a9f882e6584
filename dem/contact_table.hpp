// The contact table (STYLE.md 3: history is plain data, apart from the law that updates it).
//
// Layout: the Verlet pair list in CSR form (pairs i < j, partners of i sorted), one slot index
// per pair, and the history of the pairs in contact in compact per-thread pools (most listed
// pairs are not touching, so the history costs memory only for real contacts). The particles
// are split into contiguous ranges, one per thread; a pair belongs to the thread of its first
// particle and its history to that thread's pool, so threads open and close contacts without
// locks and in a fixed order. A list rebuild only remaps the slots: histories stay where they
// are in their pool (no copy) unless their pair changes thread.
//
// Pairs are keyed by particle ids, so a contact keeps its identity, birth time and spring
// across list rebuilds and periodic / Lees–Edwards boundary crossings.
#pragma once

#include "common/tensor.hpp"

#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

namespace enduring::dem {

/// History and last-evaluated forces of one contact (a pair whose spheres overlap): the full
/// view, as checkpoints and observers see it (Simulation rebuilds it from a StoredContact).
struct ContactState {
  double birth_time = 0.0;    ///< time of the force evaluation that first saw the overlap
  Vec3 spring = Vec3::Zero(); ///< tangential spring s (in the tangent plane)
  double fn_spring = 0.0;     ///< normal spring force at the last evaluation (repulsion > 0)
  double fn_dashpot = 0.0;    ///< normal dashpot force at the last evaluation
  double fn_total = 0.0;      ///< normal force used (differs if tension is forbidden)
  Vec3 ft = Vec3::Zero();     ///< tangential force on i from j at the last evaluation
  Vec3 branch = Vec3::Zero(); ///< x_j - x_i at the last evaluation (the state a break reports)
};

/// What the engine keeps of a contact (64 bytes, one cache line): the rest of ContactState
/// follows from it and the contact law (the normal spring force from the overlap of the branch,
/// the tangential force K_t s, or K_t s + eta_t v_t with the dashpot, whose force is then kept
/// in `ft`). The order (spring, fn_dashpot | branch, birth_time) is the one the vectorised
/// kernel (pair_kernel.cpp) reads and writes as two groups of four doubles.
struct alignas(64) StoredContact {
  Vec3 spring = Vec3::Zero();
  double fn_dashpot = 0.0;
  Vec3 branch = Vec3::Zero();
  double birth_time = 0.0;
};
static_assert(sizeof(StoredContact) == 64, "StoredContact: one cache line");

/// A thread's contact pool as the pair loop reads it: blocks of 2^shift contacts.
struct PoolView {
  StoredContact* const* blocks;
  unsigned shift;
  StoredContact& at(std::size_t slot) const {
    return blocks[slot >> shift][slot & ((std::size_t(1) << shift) - 1)];
  }
};

class ContactTable {
public:
  using Index = std::uint32_t;

  std::size_t particles() const { return offsets_.empty() ? 0 : offsets_.size() - 1; }
  std::size_t pairs() const { return partners_.size(); }
  Index begin(std::size_t i) const { return offsets_[i]; }
  Index end(std::size_t i) const { return offsets_[i + 1]; }
  Index partner(std::size_t k) const { return partners_[k]; }

  /// Thread t owns particles [first(t), first(t + 1)).
  unsigned threads() const { return unsigned(pools_.size()); }
  std::size_t first(unsigned t) const { return ranges_[t]; }
  const std::size_t* ranges_data() const { return ranges_.data(); } ///< first(0 .. threads)

  bool in_contact(std::size_t k) const { return slots_[k] >= 0; }
  /// Pair k's slot in its thread's pool, or -1 if the pair is not in contact.
  std::int32_t slot(std::size_t k) const { return slots_[k]; }
  const std::int32_t* slots() const { return slots_.data(); }
  const Index* offsets_data() const { return offsets_.data(); }
  /// The contact in slot `slot` of thread t's pool (its address never changes while it
  /// lives: the pool grows by blocks, without moving what it holds).
  StoredContact& at(unsigned t, std::size_t slot) { return pools_[t].at(slot); }
  const StoredContact& at(unsigned t, std::size_t slot) const { return pools_[t].at(slot); }
  /// Thread t's pool as the kernel reads it (valid until the next open()).
  PoolView pool_view(unsigned t) const { return {pools_[t].blocks.data(), Pool::shift}; }
  /// Thread t's tangential forces, by slot (only if forces are kept).
  Vec3* force_pool(unsigned t) { return forces_[t].data(); }
  /// The contact of pair k (owned by thread t), or nullptr if the pair is not in contact.
  StoredContact* contact(unsigned t, std::size_t k) {
    return slots_[k] < 0 ? nullptr : &pools_[t].at(std::size_t(slots_[k]));
  }
  /// Its tangential force (kept only with a tangential dashpot, see keep_forces).
  Vec3& force(unsigned t, std::size_t k) { return forces_[t][std::size_t(slots_[k])]; }
  /// Opens a contact for pair k (not in contact) in thread t's pool.
  StoredContact& open(unsigned t, std::size_t k);
  /// Closes the contact of pair k.
  void close(unsigned t, std::size_t k);

  /// Keep a tangential force per contact (only needed with a tangential dashpot). Call before
  /// the first replace().
  void keep_forces(bool keep) { keep_forces_ = keep; }
  bool keeps_forces() const { return keep_forces_; }

  /// Installs a new pair list (CSR, partners of each i sorted, all > i), splits the particles
  /// into `threads` ranges of about equal pair counts and carries every contact to the new
  /// list. On return offsets/partners hold the previous list (their storage is reused by the
  /// next build). Throws std::logic_error if a contact is missing from the new list.
  void replace(std::vector<Index>& offsets, std::vector<Index>& partners, unsigned threads);

  /// The thread that owns particle i.
  unsigned owner(std::size_t i) const;

  /// The pair list (checkpoints).
  const std::vector<Index>& offsets() const { return offsets_; }
  const std::vector<Index>& partners() const { return partners_; }

  /// Number of contacts.
  std::size_t active() const;
  /// The contact (i, j) in either order, or nullptr if those particles are not in contact.
  const StoredContact* find(std::size_t i, std::size_t j) const;
  /// Its tangential force, if forces are kept (else nullptr).
  const Vec3* find_force(std::size_t i, std::size_t j) const;

  /// Calls f(i, j, contact, force) for every contact, in order of (i, j); force is nullptr
  /// unless forces are kept.
  template <class F> void for_each_active(F&& f) const {
    for (unsigned t = 0; t < threads(); ++t)
      for (std::size_t i = ranges_[t]; i < ranges_[t + 1]; ++i)
        for (Index k = offsets_[i]; k < offsets_[i + 1]; ++k)
          if (slots_[k] >= 0) {
            const std::size_t slot = std::size_t(slots_[k]);
            f(i, std::size_t(partners_[k]), pools_[t].at(slot),
              keep_forces_ ? &forces_[t][slot] : nullptr);
          }
  }

private:
  /// A free slot of thread t's pool (the last freed first), or a new one at its end.
  std::int32_t take_slot(unsigned t);
  /// Pair k's (i, j) position in the pair list, or -1.
  std::ptrdiff_t pair_index(std::size_t i, std::size_t j) const;

  std::vector<Index> offsets_, partners_;
  std::vector<std::int32_t> slots_, spare_slots_; ///< per pair: index into its pool, or -1
  std::vector<std::size_t> ranges_;
  /// Contact histories in blocks of `block` (no reallocation: a growing pool needs no second
  /// copy of itself, so the peak memory stays at the contacts held plus one block).
  struct Pool {
    static constexpr std::size_t shift = 10, block = std::size_t(1) << shift;
    std::vector<std::unique_ptr<StoredContact[]>> owned;
    std::vector<StoredContact*> blocks; ///< owned[b].get()
    std::size_t size = 0;               ///< slots in use or free
    StoredContact& at(std::size_t slot) const { return blocks[slot >> shift][slot & (block - 1)]; }
    std::size_t push(); ///< a new slot at the end
  };
  std::vector<Pool> pools_;
  std::vector<std::vector<Vec3>> forces_;       ///< per pool slot, if kept
  std::vector<std::vector<std::int32_t>> free_; ///< per thread: free pool slots (LIFO)
  bool keep_forces_ = false;
};

} // namespace enduring::dem
