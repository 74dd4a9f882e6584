// Particles and the periodic box with Lees–Edwards images across z.
#pragma once

#include "common/tensor.hpp"

#include <cmath>
#include <cstddef>
#include <vector>

namespace enduring::dem {

/// Periodic box centred on the origin, positions in [-L/2, L/2). The image of a particle across
/// the top z face is shifted by +le_offset in x (the upper image moves with +gamma_dot L_z).
struct Box {
  Vec3 length = Vec3::Ones();
  double le_offset = 0.0; ///< x shift of the image at z + L_z, kept in [0, L_x)

  double volume() const { return length.prod(); }

  /// Lees–Edwards minimum image of a separation d = x_b - x_a.
  Vec3 minimum_image(Vec3 d) const {
    const double nz = std::nearbyint(d.z() / length.z());
    d.z() -= nz * length.z();
    d.x() -= nz * le_offset;
    d.x() -= std::nearbyint(d.x() / length.x()) * length.x();
    d.y() -= std::nearbyint(d.y() / length.y()) * length.y();
    return d;
  }

  /// The same for two positions inside the box (|d_k| < L_k, as after wrap()), with branches
  /// instead of rounding calls: the pair loop's version.
  Vec3 minimum_image_inside(Vec3 d) const {
    if (d.z() > 0.5 * length.z()) {
      d.z() -= length.z();
      d.x() -= le_offset;
    } else if (d.z() < -0.5 * length.z()) {
      d.z() += length.z();
      d.x() += le_offset;
    }
    while (d.x() > 0.5 * length.x())
      d.x() -= length.x();
    while (d.x() < -0.5 * length.x())
      d.x() += length.x();
    if (d.y() > 0.5 * length.y())
      d.y() -= length.y();
    else if (d.y() < -0.5 * length.y())
      d.y() += length.y();
    return d;
  }

  /// Maps a position back into the box; crossing z shifts x by the offset. Peculiar velocities
  /// are unchanged (SLLOD); the lab velocity u + gamma_dot z e_x changes by -+gamma_dot L_z.
  void wrap(Vec3& x) const {
    const double nz = std::floor(x.z() / length.z() + 0.5);
    x.z() -= nz * length.z();
    x.x() -= nz * le_offset;
    x.x() -= std::floor(x.x() / length.x() + 0.5) * length.x();
    x.y() -= std::floor(x.y() / length.y() + 0.5) * length.y();
  }

  /// Sets the offset for an accumulated strain: L_z strain modulo L_x.
  void set_strain(double strain) { set_offset(length.z() * strain); }
  /// Sets the offset to `shift` modulo L_x, in [0, L_x).
  void set_offset(double shift) {
    le_offset = std::fmod(shift, length.x());
    if (le_offset < 0.0)
      le_offset += length.x();
    if (le_offset >= length.x()) // -tiny + L_x rounds to L_x: the same image as 0
      le_offset = 0.0;
  }
};

/// The particles (structure of arrays; the index is the particle id, never reordered) and the
/// box. Velocities are peculiar (relative to the streaming velocity gamma_dot z e_x); spins are
/// lab-frame angular velocities.
struct System {
  Box box;
  std::vector<Vec3> position, velocity, spin;
  std::vector<double> radius, mass, inertia;

  std::size_t size() const { return position.size(); }
  /// Appends a solid sphere (I = 2/5 m R^2) and returns its id.
  std::size_t add(const Vec3& x, const Vec3& u, const Vec3& omega, double r, double m) {
    position.push_back(x);
    velocity.push_back(u);
    spin.push_back(omega);
    radius.push_back(r);
    mass.push_back(m);
    inertia.push_back(0.4 * m * r * r);
    return size() - 1;
  }
  double max_radius() const;
  double volume_fraction() const;
  /// Total peculiar momentum sum m u.
  Vec3 momentum() const;
};

} // namespace enduring::dem
