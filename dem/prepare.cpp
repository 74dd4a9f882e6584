#include "dem/prepare.hpp"

#include "common/error.hpp"
#include "common/units.hpp"
#include "dem/neighbour.hpp"

#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <utility>
#include <vector>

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
  // Numbered layer by layer in z (z slowest): the threads' particle ranges are then z slabs,
  // which simple shear in x with its gradient in z keeps apart (docs/performance.md, session 11:
  // far fewer lines shared between the threads than with x slowest).
  for (int iz = 0; iz < cells; ++iz)
    for (int iy = 0; iy < cells; ++iy)
      for (int ix = 0; ix < cells; ++ix)
        for (const auto& b : basis) {
          const Vec3 x = (Vec3(ix + b[0], iy + b[1], iz + b[2]) + Vec3::Constant(0.25)) * a -
                         0.5 * s.box.length;
          s.add(x, Vec3::Zero(), Vec3::Zero(), radius, mass);
        }
  return s;
}

namespace {

void check_random_volume_fraction(double volume_fraction) {
  if (!(volume_fraction > 0.0 && volume_fraction <= 0.62))
    throw InputError("Preparation/Volume fraction", str(volume_fraction),
                     "in (0, 0.62] for random placement");
}

/// Random sequential addition and growth into the box of s (already sized): particle i ends
/// with radii[i] and masses[i]. With equal radii the arithmetic is that of the original
/// monodisperse code (the RSA test (r0_i + r0_j)^2 is 4 r0^2 exactly; every radius follows the
/// same sequence r0, 1.005 r0, ..., capped at R).
System place_and_grow(System s, const std::vector<double>& radii, const std::vector<double>& masses,
                      double volume_fraction, std::uint64_t seed) {
  const std::size_t n = radii.size();
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> uni(-0.5, 0.5);
  // Random sequential addition with the radii at a quarter of their volume (volume fraction
  // theta_p / 4, at most 0.155).
  const double quarter = std::cbrt(0.25);
  const std::size_t max_attempts = 1000 * n + 1000;
  std::size_t attempts = 0;
  while (s.size() < n) {
    if (++attempts > max_attempts)
      throw InputError("Preparation/Particles", std::to_string(n),
                       "random sequential addition failed; use fewer particles");
    const Vec3 x = Vec3(uni(rng), uni(rng), uni(rng)).cwiseProduct(s.box.length);
    const double r0 = radii[s.size()] * quarter;
    bool free = true;
    for (std::size_t j = 0; j < s.size() && free; ++j) {
      const double contact = s.radius[j] + r0;
      free = s.box.minimum_image(s.position[j] - x).squaredNorm() >= contact * contact;
    }
    if (free)
      s.add(x, Vec3::Zero(), Vec3::Zero(), r0, masses[s.size()]);
  }
  // Growth stages: every radius up by 0.5 % (capped at its value), then geometric overlap
  // removal.
  bool growing = true;
  while (growing) {
    growing = false;
    for (std::size_t i = 0; i < n; ++i)
      if (s.radius[i] < radii[i]) {
        s.radius[i] = std::min(radii[i], s.radius[i] * 1.005);
        growing = true;
      }
    if (growing && !remove_overlaps(s, 5000))
      throw InputError("Preparation/Volume fraction", str(volume_fraction),
                       "random placement could not remove overlaps at " +
                           str(100.0 * s.radius[0] / radii[0]) + "% of the radii");
  }
  for (std::size_t i = 0; i < n; ++i)
    s.inertia[i] = 0.4 * masses[i] * radii[i] * radii[i];
  return s;
}

} // namespace

System random_placement(std::size_t n, double volume_fraction, std::uint64_t seed, double radius,
                        double mass) {
  check_random_volume_fraction(volume_fraction);
  System s;
  s.box.length = Vec3::Constant(cube_side(n, radius, volume_fraction));
  return place_and_grow(std::move(s), std::vector<double>(n, radius), std::vector<double>(n, mass),
                        volume_fraction, seed);
}

System random_placement(const std::vector<double>& radii, const std::vector<double>& masses,
                        double volume_fraction, std::uint64_t seed) {
  check_random_volume_fraction(volume_fraction);
  if (radii.size() != masses.size())
    throw InputError("Preparation/Particles", std::to_string(radii.size()) + " radii",
                     "as many masses as radii (" + std::to_string(masses.size()) + " given)");
  double volume = 0.0;
  bool equal = true;
  for (std::size_t i = 0; i < radii.size(); ++i) {
    if (!(radii[i] > 0.0) || !(masses[i] > 0.0))
      throw InputError("Preparation/Particles", "particle " + std::to_string(i),
                       "a positive radius and mass");
    volume += 4.0 / 3.0 * units::pi * radii[i] * radii[i] * radii[i];
    equal = equal && radii[i] == radii[0];
  }
  System s;
  // Equal spheres: the monodisperse function's box, to the last bit.
  s.box.length =
      Vec3::Constant(equal && !radii.empty() ? cube_side(radii.size(), radii[0], volume_fraction)
                                             : std::cbrt(volume / volume_fraction));
  return place_and_grow(std::move(s), radii, masses, volume_fraction, seed);
}

double RadiusDistribution::min() const {
  if (monodisperse())
    return radius;
  return kind == Kind::uniform ? radius * (1.0 - spread)
                               : radius * std::exp(-lognormal_cut * spread);
}

double RadiusDistribution::max() const {
  if (monodisperse())
    return radius;
  return kind == Kind::uniform ? radius * (1.0 + spread)
                               : radius * std::exp(lognormal_cut * spread);
}

RadiusDistribution::Kind parse_radius_distribution(const std::string& text,
                                                   const std::string& key) {
  if (text == "mono")
    return RadiusDistribution::Kind::mono;
  if (text == "uniform")
    return RadiusDistribution::Kind::uniform;
  if (text == "lognormal")
    return RadiusDistribution::Kind::lognormal;
  throw InputError(key, text, "one of mono, uniform, lognormal");
}

const char* radius_distribution_name(RadiusDistribution::Kind kind) {
  switch (kind) {
  case RadiusDistribution::Kind::uniform:
    return "uniform";
  case RadiusDistribution::Kind::lognormal:
    return "lognormal";
  case RadiusDistribution::Kind::mono:
    break;
  }
  return "mono";
}

std::vector<double> draw_radii(std::size_t n, const RadiusDistribution& d, std::uint64_t seed) {
  if (!(d.radius > 0.0))
    throw InputError("Particles/Radius", str(d.radius), "a positive radius");
  const double max_spread = d.kind == RadiusDistribution::Kind::lognormal
                                ? RadiusDistribution::max_lognormal_spread
                                : RadiusDistribution::max_uniform_spread;
  if (d.kind != RadiusDistribution::Kind::mono && !(d.spread >= 0.0 && d.spread <= max_spread))
    throw InputError("Particles/Radius spread", str(d.spread),
                     std::string("in [0, ") + str(max_spread) +
                         "] for Radius distribution = " + radius_distribution_name(d.kind));
  std::vector<double> r(n, d.radius);
  if (d.monodisperse())
    return r;
  std::mt19937_64 rng(seed);
  if (d.kind == RadiusDistribution::Kind::uniform) {
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    for (double& x : r)
      x = d.radius * (1.0 + d.spread * u(rng));
  } else {
    std::normal_distribution<double> g(0.0, 1.0);
    for (double& x : r) {
      double z = g(rng);
      while (std::abs(z) > RadiusDistribution::lognormal_cut)
        z = g(rng);
      x = d.radius * std::exp(d.spread * z);
    }
  }
  return r;
}

std::vector<double> constant_density_masses(const std::vector<double>& radii, double radius,
                                            double mass) {
  std::vector<double> m(radii.size());
  for (std::size_t i = 0; i < radii.size(); ++i) {
    const double q = radii[i] / radius;
    m[i] = mass * (q * q * q);
  }
  return m;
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
