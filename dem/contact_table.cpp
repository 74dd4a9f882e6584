#include "dem/contact_table.hpp"

#include <algorithm>
#include <stdexcept>
#include <string>
#include <utility>

namespace enduring::dem {

namespace {} // namespace

std::size_t ContactTable::Pool::push() {
  if (size == blocks.size() * block) {
    owned.emplace_back(new StoredContact[block]);
    blocks.push_back(owned.back().get());
  }
  return size++;
}

/// A free slot of the pool (the last freed first), or a new one at its end.
std::int32_t ContactTable::take_slot(unsigned t) {
  std::vector<std::int32_t>& free = free_[t];
  if (!free.empty()) {
    const std::int32_t slot = free.back();
    free.pop_back();
    return slot;
  }
  const std::size_t slot = pools_[t].push();
  if (keep_forces_)
    forces_[t].emplace_back(Vec3::Zero());
  return std::int32_t(slot);
}

StoredContact& ContactTable::open(unsigned t, std::size_t k) {
  const std::int32_t slot = take_slot(t);
  slots_[k] = slot;
  if (keep_forces_)
    forces_[t][std::size_t(slot)] = Vec3::Zero();
  return pools_[t].at(std::size_t(slot)) = StoredContact{};
}

void ContactTable::close(unsigned t, std::size_t k) {
  free_[t].push_back(slots_[k]);
  slots_[k] = -1;
}

void ContactTable::replace(std::vector<Index>& offsets, std::vector<Index>& partners,
                           unsigned threads) {
  const std::size_t n = offsets.size() - 1;
  // Ranges of about equal pair counts.
  std::vector<std::size_t> ranges(threads + 1, n);
  ranges[0] = 0;
  std::size_t i = 0;
  for (unsigned t = 1; t < threads; ++t) {
    const std::size_t target = partners.size() * t / threads;
    while (i < n && offsets[i] < target)
      ++i;
    ranges[t] = i;
  }
  if (pools_.size() != threads) {
    pools_.clear();
    pools_.resize(threads);
    forces_.assign(threads, {});
    free_.assign(threads, {});
  }
  spare_slots_.assign(partners.size(), -1);
  auto lost = [](std::size_t a, std::size_t b) {
    return std::logic_error("dem: contact " + std::to_string(a) + "-" + std::to_string(b) +
                            " lost on list rebuild");
  };
  const std::size_t n_old = particles();
  for (unsigned t = 0; t < threads; ++t)
    for (std::size_t a = ranges[t]; a < ranges[t + 1]; ++a) {
      if (a >= n_old)
        break;
      // Merge the two sorted partner lists of a.
      Index k_old = offsets_[a];
      const Index e_old = offsets_[a + 1];
      for (Index k = offsets[a]; k < offsets[a + 1]; ++k) {
        for (; k_old < e_old && partners_[k_old] < partners[k]; ++k_old)
          if (slots_[k_old] >= 0)
            throw lost(a, partners_[k_old]);
        if (k_old < e_old && partners_[k_old] == partners[k]) {
          const std::int32_t slot = slots_[k_old];
          if (slot >= 0) {
            const unsigned t_old = owner(a);
            if (t_old == t) {
              spare_slots_[k] = slot;
            } else { // the pair changes thread: move its history to the new pool
              const std::int32_t moved = take_slot(t);
              pools_[t].at(std::size_t(moved)) = pools_[t_old].at(std::size_t(slot));
              if (keep_forces_)
                forces_[t][std::size_t(moved)] = forces_[t_old][std::size_t(slot)];
              free_[t_old].push_back(slot);
              spare_slots_[k] = moved;
            }
          }
          ++k_old;
        }
      }
      for (; k_old < e_old; ++k_old)
        if (slots_[k_old] >= 0)
          throw lost(a, partners_[k_old]);
    }
  std::swap(offsets_, offsets);
  std::swap(partners_, partners);
  std::swap(slots_, spare_slots_);
  ranges_ = std::move(ranges);
}

unsigned ContactTable::owner(std::size_t i) const {
  const auto it = std::upper_bound(ranges_.begin(), ranges_.end(), i);
  return unsigned(it - ranges_.begin()) - 1;
}

std::size_t ContactTable::active() const {
  std::size_t n = 0;
  for (unsigned t = 0; t < threads(); ++t)
    n += pools_[t].size - free_[t].size();
  return n;
}

std::ptrdiff_t ContactTable::pair_index(std::size_t i, std::size_t j) const {
  if (i > j)
    std::swap(i, j);
  if (i + 1 >= offsets_.size())
    return -1;
  const auto first = partners_.begin() + offsets_[i];
  const auto last = partners_.begin() + offsets_[i + 1];
  const auto it = std::lower_bound(first, last, Index(j));
  if (it == last || *it != j)
    return -1;
  return it - partners_.begin();
}

const StoredContact* ContactTable::find(std::size_t i, std::size_t j) const {
  const std::ptrdiff_t k = pair_index(i, j);
  if (k < 0 || slots_[std::size_t(k)] < 0)
    return nullptr;
  return &pools_[owner(std::min(i, j))].at(std::size_t(slots_[std::size_t(k)]));
}

const Vec3* ContactTable::find_force(std::size_t i, std::size_t j) const {
  const std::ptrdiff_t k = pair_index(i, j);
  if (!keep_forces_ || k < 0 || slots_[std::size_t(k)] < 0)
    return nullptr;
  return &forces_[owner(std::min(i, j))][std::size_t(slots_[std::size_t(k)])];
}

} // namespace enduring::dem
