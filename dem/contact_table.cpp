#include "dem/contact_table.hpp"

#include <algorithm>
#include <stdexcept>
#include <string>
#include <utility>

namespace enduring::dem {

ContactState& ContactTable::open(unsigned t, std::size_t k) {
  std::vector<ContactState>& pool = pools_[t];
  std::int32_t slot;
  if (free_[t].empty()) {
    slot = std::int32_t(pool.size());
    pool.emplace_back();
  } else {
    slot = free_[t].back();
    free_[t].pop_back();
    pool[std::size_t(slot)] = ContactState{};
  }
  slots_[k] = slot;
  return pool[std::size_t(slot)];
}

void ContactTable::close(unsigned t, std::size_t k) {
  free_[t].push_back(slots_[k]);
  slots_[k] = -1;
}

void ContactTable::replace(std::vector<Index> offsets, std::vector<Index> partners,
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
  std::vector<std::int32_t> slots(partners.size(), -1);
  std::vector<std::vector<ContactState>> pools(threads);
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
      const unsigned t_old = owner(a);
      for (Index k = offsets[a]; k < offsets[a + 1]; ++k) {
        for (; k_old < e_old && partners_[k_old] < partners[k]; ++k_old)
          if (slots_[k_old] >= 0)
            throw lost(a, partners_[k_old]);
        if (k_old < e_old && partners_[k_old] == partners[k]) {
          if (slots_[k_old] >= 0) {
            slots[k] = std::int32_t(pools[t].size());
            pools[t].push_back(pools_[t_old][std::size_t(slots_[k_old])]);
          }
          ++k_old;
        }
      }
      for (; k_old < e_old; ++k_old)
        if (slots_[k_old] >= 0)
          throw lost(a, partners_[k_old]);
    }
  offsets_ = std::move(offsets);
  partners_ = std::move(partners);
  slots_ = std::move(slots);
  ranges_ = std::move(ranges);
  pools_ = std::move(pools);
  free_.assign(threads, {});
}

unsigned ContactTable::owner(std::size_t i) const {
  const auto it = std::upper_bound(ranges_.begin(), ranges_.end(), i);
  return unsigned(it - ranges_.begin()) - 1;
}

std::size_t ContactTable::active() const {
  std::size_t n = 0;
  for (unsigned t = 0; t < threads(); ++t)
    n += pools_[t].size() - free_[t].size();
  return n;
}

const ContactState* ContactTable::find(std::size_t i, std::size_t j) const {
  if (i > j)
    std::swap(i, j);
  if (i + 1 >= offsets_.size())
    return nullptr;
  const auto first = partners_.begin() + offsets_[i];
  const auto last = partners_.begin() + offsets_[i + 1];
  const auto it = std::lower_bound(first, last, Index(j));
  if (it == last || *it != j)
    return nullptr;
  const std::int32_t slot = slots_[std::size_t(it - partners_.begin())];
  return slot < 0 ? nullptr : &pools_[owner(i)][std::size_t(slot)];
}

} // namespace enduring::dem
