// Contact laws as small value types (STYLE.md 1): constants fixed at construction, one
// per-contact function each. The pair loop and the contact history live in simulation.cpp and
// contact_table.hpp.
#pragma once

#include "common/tensor.hpp"
#include "dem/config.hpp"

#include <cmath>

namespace enduring::dem {

/// Collision time pi/omega_d of a pair with contact stiffness k and reduced mass m_eff under the
/// normal dashpot R_e of Eq. 8, omega_d = sqrt(k/m_eff - (R_e/(2 m_eff))^2); 0 if overdamped.
inline double damped_collision_time(double stiffness, double m_eff, double damping) {
  const double b = damping / (2.0 * m_eff);
  const double w2 = stiffness / m_eff - b * b;
  return w2 > 0.0 ? units::pi / std::sqrt(w2) : 0.0;
}

/// Normal force of one contact, repulsion positive, split into its spring and dashpot parts.
struct NormalForce {
  double spring = 0.0;         ///< K_n (Delta/R_pair)^p
  double dashpot = 0.0;        ///< -R_e v_r
  double total = 0.0;          ///< spring + dashpot (clipped at 0 if tension is forbidden)
  double elastic_energy = 0.0; ///< integral of the spring force over the overlap
};

/// Eq. 8: F_n = K_n (Delta/R_pair)^p - R_e v_r with Delta = R_a + R_b - r and v_r = dr/dt
/// (positive when separating). R_pair = 2 R_a R_b / (R_a + R_b), which is R for equal spheres.
class NormalLaw {
public:
  explicit NormalLaw(const ContactConfig& c)
      : kn_(c.kn), damping_(c.dashpot_sign * c.damping), hertz_(c.exponent != 1.0),
        forbid_tension_(c.forbid_tension) {}

  NormalForce operator()(double overlap, double vr, double r_pair) const {
    return with_inverse_radius(overlap, vr, 1.0 / r_pair);
  }
  /// The same with 1/R_pair = (1/R_a + 1/R_b)/2 (the pair loop's form, without a division).
  NormalForce with_inverse_radius(double overlap, double vr, double inv_r_pair) const {
    const double x = overlap * inv_r_pair;
    NormalForce f;
    if (hertz_) {
      f.spring = kn_ * x * std::sqrt(x);
      f.elastic_energy = 0.4 * f.spring * overlap; // K_n R (Delta/R)^{5/2} / (5/2)
    } else {
      f.spring = kn_ * x;
      f.elastic_energy = 0.5 * f.spring * overlap;
    }
    f.dashpot = -damping_ * vr;
    f.total = total(f.spring, f.dashpot);
    return f;
  }
  /// The normal force used: spring + dashpot, clipped at zero if tension is forbidden.
  double total(double spring, double dashpot) const {
    const double t = spring + dashpot;
    return forbid_tension_ && t < 0.0 ? 0.0 : t;
  }

  double kn() const { return kn_; }
  /// R_e with its sign (Config's dashpot_sign).
  double damping() const { return damping_; }
  bool hertz() const { return hertz_; }
  bool forbids_tension() const { return forbid_tension_; }

private:
  double kn_, damping_;
  bool hertz_, forbid_tension_;
};

/// One step of the tangential law.
struct TangentialForce {
  Vec3 force = Vec3::Zero();  ///< on a from b: K_t s + eta_t v_t, capped at mu |F_n|
  Vec3 spring = Vec3::Zero(); ///< the stored spring s after the step
  bool sliding = false;
  double elastic_energy = 0.0;     ///< K_t |s|^2 / 2 after the step
  double dissipated_dashpot = 0.0; ///< work minus stored-energy change while sticking
  double dissipated_sliding = 0.0; ///< work minus stored-energy change while slipping
};

/// Linear tangential spring K_t = kt_ratio K_n / R_pair on the tangential displacement s
/// accumulated during the contact (s grows with the tangential velocity v_t of b relative to a
/// at the contact point), optional dashpot eta_t, Coulomb slip at mu |F_n| with the spring
/// reset so that it alone (with the dashpot) gives the capped force.
class TangentialLaw {
public:
  explicit TangentialLaw(const ContactConfig& c)
      : kt_ratio_kn_(c.kt_ratio * c.kn), mu_(c.mu), eta_(c.tangential_damping) {}

  double stiffness(double r_pair) const { return kt_ratio_kn_ / r_pair; }

  /// s_old, f_old: stored spring and last tangential force, both already carried into the
  /// current tangent plane (carry_spring); ds: tangential displacement of the step (v_t at the
  /// half step times dt, consistent with the drift); vt: tangential velocity now (dashpot).
  /// Dissipation = work of the force over ds by the trapezoidal rule minus the change of the
  /// stored energy: exactly zero for a sticking spring without dashpot.
  TangentialForce operator()(const Vec3& s_old, const Vec3& f_old, const Vec3& ds, const Vec3& vt,
                             double fn_abs, double r_pair) const {
    const double kt = stiffness(r_pair);
    TangentialForce t;
    t.spring = s_old + ds;
    t.force = kt * t.spring + eta_ * vt;
    const double limit = mu_ * fn_abs;
    const double f2 = t.force.squaredNorm();
    if (f2 > limit * limit) {
      t.sliding = true;
      t.force *= limit / std::sqrt(f2);
      t.spring = (t.force - eta_ * vt) / kt;
    }
    t.elastic_energy = 0.5 * kt * t.spring.squaredNorm();
    const double dissipated =
        0.5 * (f_old + t.force).dot(ds) - (t.elastic_energy - 0.5 * kt * s_old.squaredNorm());
    (t.sliding ? t.dissipated_sliding : t.dissipated_dashpot) = dissipated;
    return t;
  }

private:
  double kt_ratio_kn_, mu_, eta_;
};

/// Carries a stored tangential spring with the contact: projects it into the tangent plane of
/// the current normal n, turns it about n by the angle whose tangent is tan_twist (the pair's
/// spin about the normal, twist = dt (omega_a + omega_b)/2 . n) and restores its length. No
/// trigonometry: with p the projection, p + tan_twist n x p points along p turned by twist
/// (n x p is perpendicular to p and as long), and one square root rescales it. A rigidly
/// rotating pair therefore keeps its spring, length and orientation relative to the pair.
inline Vec3 carry_spring_tan(const Vec3& s, const Vec3& n, double tan_twist) {
  const double len2 = s.squaredNorm();
  if (len2 == 0.0)
    return s;
  const Vec3 p = s - s.dot(n) * n;
  const Vec3 q = p + tan_twist * n.cross(p);
  const double q2 = q.squaredNorm();
  if (q2 == 0.0)
    return Vec3::Zero();
  return q * std::sqrt(len2 / q2);
}

/// carry_spring_tan with the twist angle itself (|twist| < pi/2).
inline Vec3 carry_spring(const Vec3& s, const Vec3& n, double twist) {
  return carry_spring_tan(s, n, std::tan(twist));
}

} // namespace enduring::dem
