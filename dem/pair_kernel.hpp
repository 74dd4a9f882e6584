// The contact kernel of the pair loop: one touching pair's contact law (Eq. 8, the tangential
// spring carried with the contact, Coulomb slip), its forces, torques, stored state and tallies.
// The pair loop (simulation.cpp) finds the touching pairs of a chunk of particles, opens new
// contacts and closes broken ones; this kernel then evaluates the collected contacts, one at a
// time (`contact`, the portable path) or, on x86-64 processors with AVX2 and FMA, four at a time
// in structure-of-arrays registers (`contacts_avx2`, the same arithmetic lane by lane; forces
// agree with the portable path to round-off).
#pragma once

#include "common/tensor.hpp"
#include "dem/contact_law.hpp"
#include "dem/contact_table.hpp"

#include <cmath>
#include <cstddef>
#include <cstdint>

#if defined(__GNUC__) && defined(__x86_64__)
#define ENDURING_DEM_X86 1
#define ENDURING_DEM_INLINE inline __attribute__((always_inline))
#else
#define ENDURING_DEM_X86 0
#define ENDURING_DEM_INLINE inline
#endif

namespace enduring::dem::kernel {

/// The pair loop's per-particle data, written by the first pass of a step (two cache lines,
/// four groups of four doubles): the half-step velocity and spin (spring increments, consistent
/// with the drift), the velocity and spin predicted for the evaluation time (dashpots), the
/// radius and its inverse, and the inverse mass and moment of inertia (the kicks). Positions
/// are read from System.
struct alignas(64) Hot {
  Vec3 u;
  double inv_radius;
  Vec3 w;
  double radius;
  Vec3 up;
  double inv_mass;
  Vec3 wp;
  double inv_inertia;
};
static_assert(sizeof(Hot) == 128, "Hot: two cache lines");

/// Force and torque accumulators of one particle, each padded to four doubles.
struct alignas(64) Acc {
  Vec3 f;
  double pad0;
  Vec3 t;
  double pad1;
};
static_assert(sizeof(Acc) == 64, "Acc: one cache line");

/// A touching pair (i < j): the minimum-image branch d = x_j - x_i, |d|^2, and the pool slot of
/// its (already opened) contact.
struct Touch {
  Vec3 d;
  double r2;
  std::uint32_t i, j, slot, pad;
};
static_assert(sizeof(Touch) == 48, "Touch: 48 bytes");

/// The constants of one force evaluation.
struct Params {
  double rate = 0.0;   ///< shear rate in the relative velocity (gamma_dot, or 0 in the test mode)
  double rate_z = 0.0; ///< the barostat's eps_dot_z
  double dt = 0.0, half_dt = 0.0;
  double kt_ratio_kn = 0.0, mu = 0.0, eta = 0.0; ///< K_t R_pair, Coulomb mu, tangential dashpot
  double kn = 0.0, damping = 0.0;                ///< Eq. 8 (damping with its sign)
  bool hertz = false, forbid_tension = false;
};

/// Per-thread sums of one evaluation.
struct Sums {
  double moment_xz = 0.0, moment_zz = 0.0;
  double dissipated_normal = 0.0, dissipated_tangential = 0.0, dissipated_sliding = 0.0;
};

/// tan(a): the series to a^5 where it equals tan to round-off (|a| < 1e-3: the next term is
/// 17 a^7 / 315, below 1e-16 a), std::tan beyond.
ENDURING_DEM_INLINE double tan_small(double a) {
  if (std::abs(a) < 1e-3) {
    const double a2 = a * a;
    return a * (1.0 + a2 * (1.0 / 3.0 + a2 * (2.0 / 15.0)));
  }
  return std::tan(a);
}

/// One contact (t.i, t.j): Eq. 8 (linear or Hertz, dashpot, optional clipping of tension), the
/// stored spring carried into the current tangent plane (carry_spring_tan) plus the step's
/// tangential displacement, Coulomb slip, forces and torques (contact point in the middle of
/// the overlap), the stored state and the tallies. With Dashpot, force_pool holds each
/// contact's last tangential force (carried like the spring).
template <bool Dashpot>
ENDURING_DEM_INLINE void contact(const Params& p, const Hot* hot, Acc* acc, dem::PoolView pool,
                                 Vec3* force_pool, const Touch& e, Sums& y) {
  const Hot& a = hot[e.i];
  const Hot& b = hot[e.j];
  StoredContact& st = pool.at(e.slot);
  const Vec3 d = e.d;
  const double rsum = a.radius + b.radius;
  const double r = std::sqrt(e.r2);
  const Vec3 nrm = d * (1.0 / r);
  const double overlap = rsum - r;
  const double inv_rpair = 0.5 * (a.inv_radius + b.inv_radius);
  const double arm_i = a.radius - 0.5 * overlap;
  const double arm_j = b.radius - 0.5 * overlap;
  // Lab-frame relative velocity of the contact points, b = j relative to a = i: at the half
  // step (displacements, consistent with the drift) and predicted for now (dashpots).
  const Vec3 arms = arm_i * a.w + arm_j * b.w;
  Vec3 v_half = b.u - a.u - arms.cross(nrm);
  v_half.x() += p.rate * d.z();
  v_half.z() += p.rate_z * d.z(); // barostat streaming (0 at constant volume)
  Vec3 v = b.up - a.up - (arm_i * a.wp + arm_j * b.wp).cross(nrm);
  v.x() += p.rate * d.z();
  v.z() += p.rate_z * d.z();
  const double vr = v.dot(nrm);
  const Vec3 ds = (v_half - v_half.dot(nrm) * nrm) * p.dt;
  const double kt = p.kt_ratio_kn * inv_rpair;

  // Eq. 8 (NormalLaw::with_inverse_radius, inlined).
  const double x = overlap * inv_rpair;
  const double fn_spring = p.hertz ? p.kn * x * std::sqrt(x) : p.kn * x;
  const double fn_dashpot = -p.damping * vr;
  double fn_total = fn_spring + fn_dashpot;
  if (p.forbid_tension && fn_total < 0.0)
    fn_total = 0.0;

  // The stored spring carried into the current tangent plane with its length kept, turned by
  // the pair's spin about the normal (contact_law.hpp); a new contact has a zero spring.
  const double tw = tan_small(p.half_dt * (a.w + b.w).dot(nrm));
  const Vec3 s_old = carry_spring_tan(st.spring, nrm, tw);
  const Vec3 f_old = Dashpot ? carry_spring_tan(force_pool[e.slot], nrm, tw) : Vec3(kt * s_old);
  // Tangential spring with Coulomb slip (TangentialLaw, inlined).
  Vec3 spring = s_old + ds;
  Vec3 ft = kt * spring;
  Vec3 vt = Vec3::Zero();
  if (Dashpot) {
    vt = v - vr * nrm;
    ft += p.eta * vt;
  }
  // Coulomb slip: scale the force to mu |F_n| and reset the spring so that it (with the
  // dashpot) gives the capped force.
  const double limit = p.mu * std::abs(fn_total);
  const double f2 = ft.squaredNorm();
  const double e_old = 0.5 * kt * s_old.squaredNorm();
  if (f2 > limit * limit) {
    ft *= limit / std::sqrt(f2);
    spring = Dashpot ? Vec3((ft - p.eta * vt) * (1.0 / kt)) : Vec3(ft * (1.0 / kt));
    y.dissipated_sliding += 0.5 * (f_old + ft).dot(ds) - (0.5 * kt * spring.squaredNorm() - e_old);
  } else {
    // Work of the force over ds (trapezoidal) minus the stored change: zero up to round-off
    // for a sticking spring without dashpot.
    y.dissipated_tangential +=
        0.5 * (f_old + ft).dot(ds) - (0.5 * kt * spring.squaredNorm() - e_old);
  }
  const Vec3 f = -fn_total * nrm + ft; // on i from j
  const Vec3 nf = nrm.cross(f);
  acc[e.i].f += f;
  acc[e.i].t += arm_i * nf;
  acc[e.j].f -= f;
  acc[e.j].t += arm_j * nf;

  st.spring = spring;
  st.fn_dashpot = fn_dashpot;
  st.branch = d;
  if (Dashpot)
    force_pool[e.slot] = ft;

  y.moment_xz += f.x() * d.z();
  y.moment_zz += f.z() * d.z();
  // Normal power not stored in the spring: (F_spring - F_used) v_r (= R_e v_r^2 unclipped).
  y.dissipated_normal += (fn_spring - fn_total) * vr * p.dt;
}

/// What the first pass over the pairs reads: positions (inside the box), radii, the flat pair
/// list (first and second particle of pair k), the contact slots, the box.
struct PairScan {
  const double* position; ///< x, y, z of particle i at 3 i
  const double* radius;
  const std::uint32_t* first;  ///< i of pair k
  const std::uint32_t* second; ///< j of pair k
  const std::int32_t* slots;   ///< pair k's contact slot, or -1
  double lx, ly, lz, offset;   ///< box lengths and Lees–Edwards offset
};

#if ENDURING_DEM_X86
/// The first pass over pairs [k, k_end) four at a time: Lees–Edwards minimum image (the branches
/// of Box::minimum_image_inside as masks, the same arithmetic), overlap test, the touching pairs
/// appended to touches[m...] (m advanced), while m < m_stop. Stops at the first group of four
/// in which a contact forms or breaks (the caller handles it) or with fewer than four pairs
/// left; returns the first pair not handled.
__attribute__((target("avx2,fma"))) std::size_t touches_avx2(const PairScan& q, std::size_t k,
                                                             std::size_t k_end, Touch* touches,
                                                             std::size_t& m, std::size_t m_stop);

/// touches_avx2 eight pairs at a time (AVX-512F/DQ/VL; the same arithmetic lane by lane). Stops
/// at the first group of eight with a formation or a breakage, or with fewer than eight pairs
/// left (the caller continues with touches_avx2); writes up to touches[m + 7].
__attribute__((target("avx512f,avx512dq,avx512vl,avx2,fma"))) std::size_t
touches_avx512(const PairScan& q, std::size_t k, std::size_t k_end, Touch* touches, std::size_t& m,
               std::size_t m_stop);

/// The contacts touches[0, 4 floor(m/4)) without a tangential dashpot, four at a time (AVX2 and
/// FMA; call only where the processor has them). Returns how many it evaluated; the caller
/// evaluates the rest with contact<false>.
__attribute__((target("avx2,fma"))) std::size_t contacts_avx2(const Params& p, const Hot* hot,
                                                              Acc* acc, dem::PoolView pool,
                                                              const Touch* touches, std::size_t m,
                                                              Sums& y);

/// The same eight contacts at a time (AVX-512F/DQ/VL; call only where the processor has them),
/// lane by lane the arithmetic of contacts_avx2: touches[0, 8 floor(m/8)). Returns how many it
/// evaluated; the caller evaluates the rest with contacts_avx2 and contact<false>.
__attribute__((target("avx512f,avx512dq,avx512vl,avx2,fma"))) std::size_t
contacts_avx512(const Params& p, const Hot* hot, Acc* acc, dem::PoolView pool, const Touch* touches,
                std::size_t m, Sums& y);
#endif

} // namespace enduring::dem::kernel
