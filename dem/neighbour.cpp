#include "dem/neighbour.hpp"

#include "common/error.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <string>

namespace enduring::dem {

namespace {

int cell_of(double x, double length, int n) {
  const int c = int(std::floor((x / length + 0.5) * n));
  return std::clamp(c, 0, n - 1);
}

int mod(int a, int n) {
  const int r = a % n;
  return r < 0 ? r + n : r;
}

} // namespace

void NeighbourSearch::build(const System& s, double strain,
                            std::vector<ContactTable::Index>& offsets,
                            std::vector<ContactTable::Index>& partners) {
  const Box& box = s.box;
  const std::size_t n = s.size();
  r_max_ = s.max_radius();
  strain_at_build_ = strain;
  height_at_build_ = box.length.z();
  ++builds_;
  const double cut = 2.0 * r_max_ + skin_;
  for (int d = 0; d < 3; ++d)
    if (box.length[d] <= 2.0 * cut)
      throw InputError("box length " + std::to_string(box.length[d]) +
                       " must exceed twice the neighbour cut-off 2 (2 R_max + skin) = " +
                       std::to_string(2.0 * cut));

  std::array<int, 3> nc;
  for (int d = 0; d < 3; ++d)
    nc[d] = std::max(1, int(std::floor(box.length[d] / cut)));
  const double hx = box.length.x() / nc[0];
  auto flat = [&](int cx, int cy, int cz) { return (std::size_t(cz) * nc[1] + cy) * nc[0] + cx; };

  // Counting sort of the particles into cells (buffers kept between builds).
  const std::size_t ncells = std::size_t(nc[0]) * nc[1] * nc[2];
  cell_start_.assign(ncells + 1, 0);
  cell_of_.resize(n);
  members_.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const Vec3& x = s.position[i];
    cell_of_[i] = std::uint32_t(flat(cell_of(x.x(), box.length.x(), nc[0]),
                                     cell_of(x.y(), box.length.y(), nc[1]),
                                     cell_of(x.z(), box.length.z(), nc[2])));
    ++cell_start_[cell_of_[i] + 1];
  }
  for (std::size_t c = 0; c < ncells; ++c)
    cell_start_[c + 1] += cell_start_[c];
  {
    std::vector<std::uint32_t>& fill = candidates_; // scratch
    fill.assign(cell_start_.begin(), cell_start_.end() - 1);
    for (std::size_t i = 0; i < n; ++i)
      members_[fill[cell_of_[i]]++] = std::uint32_t(i);
  }

  // Each particle's partners j > i from the cells within reach, written in id order (CSR
  // directly, no global sort); a cell layer seen across the z face is searched over the x
  // range shifted by the Lees–Edwards offset.
  offsets.assign(n + 1, 0);
  partners.clear();
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t home = cell_of_[i];
    const int cx = int(home % std::size_t(nc[0]));
    const int cy = int((home / std::size_t(nc[0])) % std::size_t(nc[1]));
    const int cz = int(home / (std::size_t(nc[0]) * std::size_t(nc[1])));
    candidates_.clear();
    for (int dz = -1; dz <= 1; ++dz) {
      const int z = cz + dz;
      // The layer beyond the top face is the bottom layer shifted by +offset, and
      // conversely: look for partners at x - shift in the unshifted layer.
      const double shift = z >= nc[2] ? box.le_offset : (z < 0 ? -box.le_offset : 0.0);
      const double lo = -0.5 * box.length.x() + cx * hx - shift - hx;
      const double hi = lo + 3.0 * hx;
      const int x_first = int(std::floor((lo + 0.5 * box.length.x()) / hx));
      const int x_last = int(std::ceil((hi + 0.5 * box.length.x()) / hx)) - 1;
      for (int dy = -1; dy <= 1; ++dy)
        for (int x = x_first; x <= x_last; ++x)
          candidates_.push_back(
              std::uint32_t(flat(mod(x, nc[0]), mod(cy + dy, nc[1]), mod(z, nc[2]))));
    }
    std::sort(candidates_.begin(), candidates_.end());
    candidates_.erase(std::unique(candidates_.begin(), candidates_.end()), candidates_.end());
    const std::size_t start = partners.size();
    for (const std::uint32_t c : candidates_)
      for (std::size_t b = cell_start_[c]; b < cell_start_[c + 1]; ++b) {
        const std::size_t j = members_[b];
        if (j <= i)
          continue;
        const double rc = s.radius[i] + s.radius[j] + skin_;
        if (box.minimum_image_inside(s.position[j] - s.position[i]).squaredNorm() < rc * rc)
          partners.push_back(ContactTable::Index(j));
      }
    std::sort(partners.begin() + std::ptrdiff_t(start), partners.end());
    offsets[i + 1] = ContactTable::Index(partners.size());
  }
}

} // namespace enduring::dem
