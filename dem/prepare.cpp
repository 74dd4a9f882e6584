#include "dem/prepare.hpp"

#include "common/error.hpp"
#include "common/units.hpp"
#include "dem/neighbour.hpp"

#include <algorithm>
#include <cmath>
#include <random>
#include <string>

namespace enduring::dem {

namespace {

std::string str(double v) {
  return std::to_string(v);
}

double cube_side(std::size_t n, double radius, double volume_fraction) {
  return std::cbrt(double(n) * 4.0 / 3.0 * units::pi * std::pow(radius, 3) / volume_fraction);
}

/// Pushes overlapping pairs apart along their line of centres, each by half the overlap plus a
/// margin (Gauss-Seidel sweeps), until no pair overlaps. Returns false if that did not happen
/// within max_sweeps.
bool remove_overlaps(System& s, int max_sweeps) {
  NeighbourSearch search(0.5 * s.max_radius());
  std::vector<ContactTable::Index> offsets, partners;
  for (int sweep = 0; sweep < max_sweeps; ++sweep) {
    if (sweep % 4 == 0)
      search.build(s, 0.0, offsets, partners);
    bool any = false;
    for (std::size_t i = 0; i < s.size(); ++i)
      for (auto k = offsets[i]; k < offsets[i + 1]; ++k) {
        const std::size_t j = partners[k];
        const Vec3 d = s.box.minimum_image(s.position[j] - s.position[i]);
        const double r = d.norm();
        const double overlap = s.radius[i] + s.radius[j] - r;
        if (overlap <= 0.0)
          continue;
        any = true;
        const Vec3 shift = (0.5 * overlap + 1e-4 * s.radius[i]) / r * d;
        s.position[i] -= shift;
        s.position[j] += shift;
        s.box.wrap(s.position[i]);
        s.box.wrap(s.position[j]);
      }
    if (!any)
      return true;
  }
  return false;
}

} // namespace

System fcc_lattice(int cells, double volume_fraction, double radius, double mass) {
  if (cells < 1)
    throw InputError("Preparation/Lattice cells", std::to_string(cells), "an integer >= 1");
  if (!(volume_fraction > 0.0 && volume_fraction <= fcc_max_volume_fraction))
    throw InputError("Preparation/Volume fraction", str(volume_fraction),
                     "in (0, 0.74048] for an FCC lattice without overlaps");
  const double a = std::cbrt(16.0 * units::pi * std::pow(radius, 3) / (3.0 * volume_fraction));
  System s;
  s.box.length = Vec3::Constant(cells * a);
  const double basis[4][3] = {{0, 0, 0}, {0.5, 0.5, 0}, {0.5, 0, 0.5}, {0, 0.5, 0.5}};
  for (int ix = 0; ix < cells; ++ix)
    for (int iy = 0; iy < cells; ++iy)
      for (int iz = 0; iz < cells; ++iz)
        for (const auto& b : basis) {
          const Vec3 x = (Vec3(ix + b[0], iy + b[1], iz + b[2]) + Vec3::Constant(0.25)) * a -
                         0.5 * s.box.length;
          s.add(x, Vec3::Zero(), Vec3::Zero(), radius, mass);
        }
  return s;
}

System random_placement(std::size_t n, double volume_fraction, std::uint64_t seed, double radius,
                        double mass) {
  if (!(volume_fraction > 0.0 && volume_fraction <= 0.62))
    throw InputError("Preparation/Volume fraction", str(volume_fraction),
                     "in (0, 0.62] for random placement");
  System s;
  s.box.length = Vec3::Constant(cube_side(n, radius, volume_fraction));
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> uni(-0.5, 0.5);
  // Random sequential addition with radius r0 (volume fraction theta_p / 4 at most 0.155).
  const double r0 = radius * std::cbrt(0.25);
  const std::size_t max_attempts = 1000 * n + 1000;
  std::size_t attempts = 0;
  while (s.size() < n) {
    if (++attempts > max_attempts)
      throw InputError("Preparation/Particles", std::to_string(n),
                       "random sequential addition failed; use fewer particles");
    const Vec3 x = Vec3(uni(rng), uni(rng), uni(rng)).cwiseProduct(s.box.length);
    bool free = true;
    for (std::size_t j = 0; j < s.size() && free; ++j)
      free = s.box.minimum_image(s.position[j] - x).squaredNorm() >= 4.0 * r0 * r0;
    if (free)
      s.add(x, Vec3::Zero(), Vec3::Zero(), r0, mass);
  }
  // Growth stages: radius up by 0.5 %, then geometric overlap removal.
  double r = r0;
  while (r < radius) {
    r = std::min(radius, r * 1.005);
    std::fill(s.radius.begin(), s.radius.end(), r);
    if (!remove_overlaps(s, 5000))
      throw InputError("Preparation/Volume fraction", str(volume_fraction),
                       "random placement could not remove overlaps at radius " + str(r));
  }
  for (std::size_t i = 0; i < n; ++i)
    s.inertia[i] = 0.4 * mass * radius * radius;
  return s;
}

void assign_random_velocities(System& s, double rms_speed, std::uint64_t seed, double rms_spin) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0.0, 1.0);
  Vec3 p = Vec3::Zero();
  double m_total = 0.0;
  for (std::size_t i = 0; i < s.size(); ++i) {
    s.velocity[i] = Vec3(g(rng), g(rng), g(rng));
    s.spin[i] = rms_spin / std::sqrt(3.0) * Vec3(g(rng), g(rng), g(rng));
    p += s.mass[i] * s.velocity[i];
    m_total += s.mass[i];
  }
  double m_u2 = 0.0;
  for (std::size_t i = 0; i < s.size(); ++i) {
    s.velocity[i] -= p / m_total;
    m_u2 += s.mass[i] * s.velocity[i].squaredNorm();
  }
  const double scale = m_u2 > 0.0 ? rms_speed * std::sqrt(m_total / m_u2) : 0.0;
  for (Vec3& u : s.velocity)
    u *= scale;
}

} // namespace enduring::dem
