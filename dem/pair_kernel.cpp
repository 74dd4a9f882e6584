// The contact kernel four contacts at a time (AVX2 + FMA): kernel::contact<false> (see
// pair_kernel.hpp) evaluated in four lanes, the particle and contact records moved between
// their array-of-structures layout and the registers by 4x4 transposes. Lane by lane the
// arithmetic is that of the portable path (with fused multiply-adds, so equal to round-off).
// On processors with AVX-512 the same lane arithmetic runs eight contacts at a time
// (contacts_avx512: the records moved by the same 4x4 transposes, two per eight lanes).
#include "dem/pair_kernel.hpp"

#if ENDURING_DEM_X86
// GCC 12's AVX-512 intrinsics (extract, cast, max, sqrt) pass a self-initialised "undefined"
// register, which -W(maybe-)uninitialized reports wherever they are inlined: off for this file.
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"
#include <immintrin.h>

namespace enduring::dem::kernel {

namespace {

using V = __m256d;

#define ENDURING_AVX inline __attribute__((target("avx2,fma"), always_inline))

/// Rows r0..r3 to columns c0..c3 (its own inverse).
ENDURING_AVX void transpose(V r0, V r1, V r2, V r3, V& c0, V& c1, V& c2, V& c3) {
  const V t0 = _mm256_unpacklo_pd(r0, r1); // r0[0] r1[0] r0[2] r1[2]
  const V t1 = _mm256_unpackhi_pd(r0, r1); // r0[1] r1[1] r0[3] r1[3]
  const V t2 = _mm256_unpacklo_pd(r2, r3);
  const V t3 = _mm256_unpackhi_pd(r2, r3);
  c0 = _mm256_permute2f128_pd(t0, t2, 0x20);
  c1 = _mm256_permute2f128_pd(t1, t3, 0x20);
  c2 = _mm256_permute2f128_pd(t0, t2, 0x31);
  c3 = _mm256_permute2f128_pd(t1, t3, 0x31);
}

/// The quads at offset `at` (doubles) of four records, as four component vectors.
ENDURING_AVX void gather(const double* const* rec, int at, V& c0, V& c1, V& c2, V& c3) {
  transpose(_mm256_load_pd(rec[0] + at), _mm256_load_pd(rec[1] + at), _mm256_load_pd(rec[2] + at),
            _mm256_load_pd(rec[3] + at), c0, c1, c2, c3);
}

ENDURING_AVX V add(V a, V b) {
  return _mm256_add_pd(a, b);
}
ENDURING_AVX V sub(V a, V b) {
  return _mm256_sub_pd(a, b);
}
ENDURING_AVX V mul(V a, V b) {
  return _mm256_mul_pd(a, b);
}
ENDURING_AVX V fma(V a, V b, V c) {
  return _mm256_fmadd_pd(a, b, c);
} // a b + c
ENDURING_AVX V fnma(V a, V b, V c) {
  return _mm256_fnmadd_pd(a, b, c);
} // c - a b
ENDURING_AVX V fms(V a, V b, V c) {
  return _mm256_fmsub_pd(a, b, c);
} // a b - c
ENDURING_AVX V dot(V ax, V ay, V az, V bx, V by, V bz) {
  return fma(ax, bx, fma(ay, by, mul(az, bz)));
}
/// (p[0], p[1], p[2], 0): one particle's position as a row.
ENDURING_AVX V load_xyz(const double* p) {
  return _mm256_insertf128_pd(_mm256_castpd128_pd256(_mm_loadu_pd(p)), _mm_load_sd(p + 2), 1);
}
ENDURING_AVX double hsum(V a) {
  const __m128d s = _mm_add_pd(_mm256_castpd256_pd128(a), _mm256_extractf128_pd(a, 1));
  return _mm_cvtsd_f64(_mm_add_sd(s, _mm_unpackhi_pd(s, s)));
}

} // namespace

__attribute__((target("avx2,fma"))) std::size_t contacts_avx2(const Params& p, const Hot* hot,
                                                              Acc* acc, dem::PoolView pool,
                                                              const Touch* touches, std::size_t m,
                                                              Sums& y) {
  const std::size_t n4 = m & ~std::size_t(3);
  const V zero = _mm256_setzero_pd(), one = _mm256_set1_pd(1.0), half = _mm256_set1_pd(0.5);
  const V rate = _mm256_set1_pd(p.rate), rate_z = _mm256_set1_pd(p.rate_z);
  const V dt = _mm256_set1_pd(p.dt), half_dt = _mm256_set1_pd(p.half_dt);
  const V ktr = _mm256_set1_pd(p.kt_ratio_kn), mu = _mm256_set1_pd(p.mu);
  const V kn = _mm256_set1_pd(p.kn), neg_damping = _mm256_set1_pd(-p.damping);
  const V abs_mask = _mm256_castsi256_pd(_mm256_set1_epi64x(0x7fffffffffffffffLL));
  const V tan_limit = _mm256_set1_pd(1e-3);
  const V third = _mm256_set1_pd(1.0 / 3.0), two_15 = _mm256_set1_pd(2.0 / 15.0);
  V mxz = zero, mzz = zero, diss_n = zero, diss_t = zero, diss_s = zero;

  for (std::size_t c = 0; c < n4; c += 4) {
    const Touch* e = touches + c;
    const double *A[4], *B[4];
    double* S[4];
    double *FA[4], *FB[4];
    for (int l = 0; l < 4; ++l) {
      A[l] = reinterpret_cast<const double*>(hot + e[l].i);
      B[l] = reinterpret_cast<const double*>(hot + e[l].j);
      S[l] = reinterpret_cast<double*>(&pool.at(e[l].slot));
      FA[l] = reinterpret_cast<double*>(acc + e[l].i);
      FB[l] = reinterpret_cast<double*>(acc + e[l].j);
    }
    // The branch and |d|^2 (Touch: d, r2 contiguous).
    V dx, dy, dz, r2;
    transpose(_mm256_loadu_pd(e[0].d.data()), _mm256_loadu_pd(e[1].d.data()),
              _mm256_loadu_pd(e[2].d.data()), _mm256_loadu_pd(e[3].d.data()), dx, dy, dz, r2);
    // Hot: u, 1/R | w, R | up, - | wp, -.
    V aux, auy, auz, air, awx, awy, awz, ar, apx, apy, apz, aq, aqx, aqy, aqz, aq2;
    gather(A, 0, aux, auy, auz, air);
    gather(A, 4, awx, awy, awz, ar);
    gather(A, 8, apx, apy, apz, aq);
    gather(A, 12, aqx, aqy, aqz, aq2);
    V bux, buy, buz, bir, bwx, bwy, bwz, br, bpx, bpy, bpz, bq, bqx, bqy, bqz, bq2;
    gather(B, 0, bux, buy, buz, bir);
    gather(B, 4, bwx, bwy, bwz, br);
    gather(B, 8, bpx, bpy, bpz, bq);
    gather(B, 12, bqx, bqy, bqz, bq2);
    // The stored spring (StoredContact: spring, fn_dashpot | branch, birth time).
    V sx, sy, sz, s3;
    transpose(_mm256_loadu_pd(S[0]), _mm256_loadu_pd(S[1]), _mm256_loadu_pd(S[2]),
              _mm256_loadu_pd(S[3]), sx, sy, sz, s3);

    const V r = _mm256_sqrt_pd(r2);
    const V inv_r = _mm256_div_pd(one, r);
    const V nx = mul(dx, inv_r), ny = mul(dy, inv_r), nz = mul(dz, inv_r);
    const V overlap = sub(add(ar, br), r);
    const V inv_rpair = mul(half, add(air, bir));
    const V arm_i = fnma(half, overlap, ar);
    const V arm_j = fnma(half, overlap, br);
    // Relative velocity of the contact points at the half step and predicted for now.
    const V cx = fma(arm_i, awx, mul(arm_j, bwx)), cy = fma(arm_i, awy, mul(arm_j, bwy)),
            cz = fma(arm_i, awz, mul(arm_j, bwz));
    V vhx = sub(sub(bux, aux), fms(cy, nz, mul(cz, ny)));
    const V vhy = sub(sub(buy, auy), fms(cz, nx, mul(cx, nz)));
    V vhz = sub(sub(buz, auz), fms(cx, ny, mul(cy, nx)));
    vhx = fma(rate, dz, vhx);
    vhz = fma(rate_z, dz, vhz);
    const V qx = fma(arm_i, aqx, mul(arm_j, bqx)), qy = fma(arm_i, aqy, mul(arm_j, bqy)),
            qz = fma(arm_i, aqz, mul(arm_j, bqz));
    V vx = sub(sub(bpx, apx), fms(qy, nz, mul(qz, ny)));
    const V vy = sub(sub(bpy, apy), fms(qz, nx, mul(qx, nz)));
    V vz = sub(sub(bpz, apz), fms(qx, ny, mul(qy, nx)));
    vx = fma(rate, dz, vx);
    vz = fma(rate_z, dz, vz);
    const V vr = dot(vx, vy, vz, nx, ny, nz);
    const V vhn = dot(vhx, vhy, vhz, nx, ny, nz);
    const V dsx = mul(fnma(vhn, nx, vhx), dt), dsy = mul(fnma(vhn, ny, vhy), dt),
            dsz = mul(fnma(vhn, nz, vhz), dt);
    const V kt = mul(ktr, inv_rpair);

    // Eq. 8.
    const V xn = mul(overlap, inv_rpair);
    V fn_spring = mul(kn, xn);
    if (p.hertz)
      fn_spring = mul(fn_spring, _mm256_sqrt_pd(xn));
    const V fn_dashpot = mul(neg_damping, vr);
    V fn_total = add(fn_spring, fn_dashpot);
    if (p.forbid_tension)
      fn_total = _mm256_max_pd(fn_total, zero);

    // The stored spring carried into the current tangent plane (carry_spring_tan).
    const V twist = mul(half_dt, dot(add(awx, bwx), add(awy, bwy), add(awz, bwz), nx, ny, nz));
    const V tw2 = mul(twist, twist);
    V tw = mul(twist, fma(tw2, fma(tw2, two_15, third), one));
    const V big = _mm256_cmp_pd(_mm256_and_pd(twist, abs_mask), tan_limit, _CMP_GE_OQ);
    if (_mm256_movemask_pd(big)) { // rare: std::tan in the lanes beyond the series' range
      alignas(32) double a[4], t[4];
      _mm256_store_pd(a, twist);
      _mm256_store_pd(t, tw);
      for (int l = 0; l < 4; ++l)
        if (!(std::abs(a[l]) < 1e-3))
          t[l] = std::tan(a[l]);
      tw = _mm256_load_pd(t);
    }
    const V len2 = dot(sx, sy, sz, sx, sy, sz);
    const V sn = dot(sx, sy, sz, nx, ny, nz);
    const V px = fnma(sn, nx, sx), py = fnma(sn, ny, sy), pz = fnma(sn, nz, sz);
    // q = p + tan(twist) n x p
    const V ux = fma(tw, fms(ny, pz, mul(nz, py)), px);
    const V uy = fma(tw, fms(nz, px, mul(nx, pz)), py);
    const V uz = fma(tw, fms(nx, py, mul(ny, px)), pz);
    const V q2 = dot(ux, uy, uz, ux, uy, uz);
    const V keep =
        _mm256_and_pd(_mm256_cmp_pd(len2, zero, _CMP_NEQ_OQ), _mm256_cmp_pd(q2, zero, _CMP_NEQ_OQ));
    const V scale = _mm256_and_pd(_mm256_sqrt_pd(_mm256_div_pd(len2, q2)), keep);
    const V sox = mul(ux, scale), soy = mul(uy, scale), soz = mul(uz, scale);

    // Tangential spring with Coulomb slip.
    V spx = add(sox, dsx), spy = add(soy, dsy), spz = add(soz, dsz);
    V ftx = mul(kt, spx), fty = mul(kt, spy), ftz = mul(kt, spz);
    const V limit = mul(mu, _mm256_and_pd(fn_total, abs_mask));
    const V f2 = dot(ftx, fty, ftz, ftx, fty, ftz);
    const V e_old = mul(mul(half, kt), dot(sox, soy, soz, sox, soy, soz));
    const V slip = _mm256_cmp_pd(f2, mul(limit, limit), _CMP_GT_OQ);
    if (_mm256_movemask_pd(slip)) {
      const V cap = _mm256_blendv_pd(one, _mm256_div_pd(limit, _mm256_sqrt_pd(f2)), slip);
      ftx = mul(ftx, cap);
      fty = mul(fty, cap);
      ftz = mul(ftz, cap);
      const V inv_kt = _mm256_div_pd(one, kt);
      spx = _mm256_blendv_pd(spx, mul(ftx, inv_kt), slip);
      spy = _mm256_blendv_pd(spy, mul(fty, inv_kt), slip);
      spz = _mm256_blendv_pd(spz, mul(ftz, inv_kt), slip);
    }
    // Work over ds (trapezoidal, f_old = K_t s_old) minus the stored change.
    const V work =
        mul(half, dot(fma(kt, sox, ftx), fma(kt, soy, fty), fma(kt, soz, ftz), dsx, dsy, dsz));
    const V diss = sub(work, fms(mul(half, kt), dot(spx, spy, spz, spx, spy, spz), e_old));
    diss_s = add(diss_s, _mm256_and_pd(diss, slip));
    diss_t = add(diss_t, _mm256_andnot_pd(slip, diss));

    // Force on i from j, torques with the contact point in the middle of the overlap.
    const V fx = fnma(fn_total, nx, ftx), fy = fnma(fn_total, ny, fty),
            fz = fnma(fn_total, nz, ftz);
    const V nfx = fms(ny, fz, mul(nz, fy)), nfy = fms(nz, fx, mul(nx, fz)),
            nfz = fms(nx, fy, mul(ny, fx));
    mxz = fma(fx, dz, mxz);
    mzz = fma(fz, dz, mzz);
    diss_n = fma(mul(sub(fn_spring, fn_total), vr), dt, diss_n);

    // Stored state: spring, fn_dashpot | branch (from the touch record), birth time kept.
    V o0, o1, o2, o3;
    transpose(spx, spy, spz, fn_dashpot, o0, o1, o2, o3);
    const V out[4] = {o0, o1, o2, o3};
    for (int l = 0; l < 4; ++l) {
      _mm256_storeu_pd(S[l], out[l]);
      _mm256_storeu_pd(S[l] + 4, _mm256_blend_pd(_mm256_loadu_pd(e[l].d.data()),
                                                 _mm256_loadu_pd(S[l] + 4), 0x8));
    }
    // Forces and torques, lane by lane in contact order (lanes may share a particle).
    V f0, f1, f2l, f3, ti0, ti1, ti2, ti3, tj0, tj1, tj2, tj3;
    transpose(fx, fy, fz, zero, f0, f1, f2l, f3);
    transpose(mul(arm_i, nfx), mul(arm_i, nfy), mul(arm_i, nfz), zero, ti0, ti1, ti2, ti3);
    transpose(mul(arm_j, nfx), mul(arm_j, nfy), mul(arm_j, nfz), zero, tj0, tj1, tj2, tj3);
    const V F[4] = {f0, f1, f2l, f3}, TI[4] = {ti0, ti1, ti2, ti3}, TJ[4] = {tj0, tj1, tj2, tj3};
    for (int l = 0; l < 4; ++l) {
      _mm256_store_pd(FA[l], add(_mm256_load_pd(FA[l]), F[l]));
      _mm256_store_pd(FA[l] + 4, add(_mm256_load_pd(FA[l] + 4), TI[l]));
      _mm256_store_pd(FB[l], sub(_mm256_load_pd(FB[l]), F[l]));
      _mm256_store_pd(FB[l] + 4, add(_mm256_load_pd(FB[l] + 4), TJ[l]));
    }
  }
  y.moment_xz += hsum(mxz);
  y.moment_zz += hsum(mzz);
  y.dissipated_normal += hsum(diss_n);
  y.dissipated_tangential += hsum(diss_t);
  y.dissipated_sliding += hsum(diss_s);
  return n4;
}

namespace {

using W = __m512d;
using M = __mmask8;

#define ENDURING_AVX512                                                                            \
  inline __attribute__((target("avx512f,avx512dq,avx512vl,avx2,fma"), always_inline))

/// Two four-lane vectors as one eight-lane vector (lanes 0-3: lo).
ENDURING_AVX512 W cat(V lo, V hi) {
  return _mm512_insertf64x4(_mm512_castpd256_pd512(lo), hi, 1);
}
ENDURING_AVX512 V lo4(W a) {
  return _mm512_castpd512_pd256(a);
}
ENDURING_AVX512 V hi4(W a) {
  return _mm512_extractf64x4_pd(a, 1);
}
/// The quads at offset `at` of eight records (the four-lane gather twice).
ENDURING_AVX512 void gather8(const double* const* rec, int at, W& c0, W& c1, W& c2, W& c3) {
  V a0, a1, a2, a3, b0, b1, b2, b3;
  gather(rec, at, a0, a1, a2, a3);
  gather(rec + 4, at, b0, b1, b2, b3);
  c0 = cat(a0, b0);
  c1 = cat(a1, b1);
  c2 = cat(a2, b2);
  c3 = cat(a3, b3);
}
/// The same for unaligned records.
ENDURING_AVX512 void gather8u(const double* const* rec, W& c0, W& c1, W& c2, W& c3) {
  V a0, a1, a2, a3, b0, b1, b2, b3;
  transpose(_mm256_loadu_pd(rec[0]), _mm256_loadu_pd(rec[1]), _mm256_loadu_pd(rec[2]),
            _mm256_loadu_pd(rec[3]), a0, a1, a2, a3);
  transpose(_mm256_loadu_pd(rec[4]), _mm256_loadu_pd(rec[5]), _mm256_loadu_pd(rec[6]),
            _mm256_loadu_pd(rec[7]), b0, b1, b2, b3);
  c0 = cat(a0, b0);
  c1 = cat(a1, b1);
  c2 = cat(a2, b2);
  c3 = cat(a3, b3);
}
/// Four eight-lane components as eight rows of four (lane l: rows[l]).
ENDURING_AVX512 void scatter_rows(W c0, W c1, W c2, W c3, V* rows) {
  transpose(lo4(c0), lo4(c1), lo4(c2), lo4(c3), rows[0], rows[1], rows[2], rows[3]);
  transpose(hi4(c0), hi4(c1), hi4(c2), hi4(c3), rows[4], rows[5], rows[6], rows[7]);
}
ENDURING_AVX512 W add8(W a, W b) {
  return _mm512_add_pd(a, b);
}
ENDURING_AVX512 W sub8(W a, W b) {
  return _mm512_sub_pd(a, b);
}
ENDURING_AVX512 W mul8(W a, W b) {
  return _mm512_mul_pd(a, b);
}
ENDURING_AVX512 W fma8(W a, W b, W c) {
  return _mm512_fmadd_pd(a, b, c);
} // a b + c
ENDURING_AVX512 W fnma8(W a, W b, W c) {
  return _mm512_fnmadd_pd(a, b, c);
} // c - a b
ENDURING_AVX512 W fms8(W a, W b, W c) {
  return _mm512_fmsub_pd(a, b, c);
} // a b - c
/// sqrt (the zero-masked form: GCC 12's unmasked one reads an undefined register).
ENDURING_AVX512 W sqrt8(W a) {
  return _mm512_maskz_sqrt_pd(M(0xff), a);
}
ENDURING_AVX512 W dot8(W ax, W ay, W az, W bx, W by, W bz) {
  return fma8(ax, bx, fma8(ay, by, mul8(az, bz)));
}

} // namespace

__attribute__((target("avx512f,avx512dq,avx512vl,avx2,fma"))) std::size_t
contacts_avx512(const Params& p, const Hot* hot, Acc* acc, dem::PoolView pool, const Touch* touches,
                std::size_t m, Sums& y) {
  const std::size_t n8 = m & ~std::size_t(7);
  const W zero = _mm512_setzero_pd(), one = _mm512_set1_pd(1.0), half = _mm512_set1_pd(0.5);
  const W rate = _mm512_set1_pd(p.rate), rate_z = _mm512_set1_pd(p.rate_z);
  const W dt = _mm512_set1_pd(p.dt), half_dt = _mm512_set1_pd(p.half_dt);
  const W ktr = _mm512_set1_pd(p.kt_ratio_kn), mu = _mm512_set1_pd(p.mu);
  const W kn = _mm512_set1_pd(p.kn), neg_damping = _mm512_set1_pd(-p.damping);
  const W tan_limit = _mm512_set1_pd(1e-3);
  const W third = _mm512_set1_pd(1.0 / 3.0), two_15 = _mm512_set1_pd(2.0 / 15.0);
  W mxz = zero, mzz = zero, diss_n = zero, diss_t = zero, diss_s = zero;

  for (std::size_t c = 0; c < n8; c += 8) {
    const Touch* e = touches + c;
    const double *A[8], *B[8], *D[8];
    double* S[8];
    double *FA[8], *FB[8];
    for (int l = 0; l < 8; ++l) {
      A[l] = reinterpret_cast<const double*>(hot + e[l].i);
      B[l] = reinterpret_cast<const double*>(hot + e[l].j);
      D[l] = e[l].d.data();
      S[l] = reinterpret_cast<double*>(&pool.at(e[l].slot));
      FA[l] = reinterpret_cast<double*>(acc + e[l].i);
      FB[l] = reinterpret_cast<double*>(acc + e[l].j);
    }
    // The lane arithmetic of contacts_avx2, eight lanes at a time.
    W dx, dy, dz, r2;
    gather8u(D, dx, dy, dz, r2);
    W aux, auy, auz, air, awx, awy, awz, ar, apx, apy, apz, aq, aqx, aqy, aqz, aq2;
    gather8(A, 0, aux, auy, auz, air);
    gather8(A, 4, awx, awy, awz, ar);
    gather8(A, 8, apx, apy, apz, aq);
    gather8(A, 12, aqx, aqy, aqz, aq2);
    W bux, buy, buz, bir, bwx, bwy, bwz, br, bpx, bpy, bpz, bq, bqx, bqy, bqz, bq2;
    gather8(B, 0, bux, buy, buz, bir);
    gather8(B, 4, bwx, bwy, bwz, br);
    gather8(B, 8, bpx, bpy, bpz, bq);
    gather8(B, 12, bqx, bqy, bqz, bq2);
    W sx, sy, sz, s3;
    gather8u(S, sx, sy, sz, s3);

    const W r = sqrt8(r2);
    const W inv_r = _mm512_div_pd(one, r);
    const W nx = mul8(dx, inv_r), ny = mul8(dy, inv_r), nz = mul8(dz, inv_r);
    const W overlap = sub8(add8(ar, br), r);
    const W inv_rpair = mul8(half, add8(air, bir));
    const W arm_i = fnma8(half, overlap, ar);
    const W arm_j = fnma8(half, overlap, br);
    const W cx = fma8(arm_i, awx, mul8(arm_j, bwx)), cy = fma8(arm_i, awy, mul8(arm_j, bwy)),
            cz = fma8(arm_i, awz, mul8(arm_j, bwz));
    W vhx = sub8(sub8(bux, aux), fms8(cy, nz, mul8(cz, ny)));
    const W vhy = sub8(sub8(buy, auy), fms8(cz, nx, mul8(cx, nz)));
    W vhz = sub8(sub8(buz, auz), fms8(cx, ny, mul8(cy, nx)));
    vhx = fma8(rate, dz, vhx);
    vhz = fma8(rate_z, dz, vhz);
    const W qx = fma8(arm_i, aqx, mul8(arm_j, bqx)), qy = fma8(arm_i, aqy, mul8(arm_j, bqy)),
            qz = fma8(arm_i, aqz, mul8(arm_j, bqz));
    W vx = sub8(sub8(bpx, apx), fms8(qy, nz, mul8(qz, ny)));
    const W vy = sub8(sub8(bpy, apy), fms8(qz, nx, mul8(qx, nz)));
    W vz = sub8(sub8(bpz, apz), fms8(qx, ny, mul8(qy, nx)));
    vx = fma8(rate, dz, vx);
    vz = fma8(rate_z, dz, vz);
    const W vr = dot8(vx, vy, vz, nx, ny, nz);
    const W vhn = dot8(vhx, vhy, vhz, nx, ny, nz);
    const W dsx = mul8(fnma8(vhn, nx, vhx), dt), dsy = mul8(fnma8(vhn, ny, vhy), dt),
            dsz = mul8(fnma8(vhn, nz, vhz), dt);
    const W kt = mul8(ktr, inv_rpair);

    // Eq. 8.
    const W xn = mul8(overlap, inv_rpair);
    W fn_spring = mul8(kn, xn);
    if (p.hertz)
      fn_spring = mul8(fn_spring, sqrt8(xn));
    const W fn_dashpot = mul8(neg_damping, vr);
    W fn_total = add8(fn_spring, fn_dashpot);
    if (p.forbid_tension)
      fn_total = _mm512_maskz_max_pd(M(0xff), fn_total, zero);

    // The stored spring carried into the current tangent plane (carry_spring_tan).
    const W twist = mul8(half_dt, dot8(add8(awx, bwx), add8(awy, bwy), add8(awz, bwz), nx, ny, nz));
    const W tw2 = mul8(twist, twist);
    W tw = mul8(twist, fma8(tw2, fma8(tw2, two_15, third), one));
    const M big = _mm512_cmp_pd_mask(_mm512_abs_pd(twist), tan_limit, _CMP_GE_OQ);
    if (big) { // rare: std::tan in the lanes beyond the series' range
      alignas(64) double a[8], t[8];
      _mm512_store_pd(a, twist);
      _mm512_store_pd(t, tw);
      for (int l = 0; l < 8; ++l)
        if (!(std::abs(a[l]) < 1e-3))
          t[l] = std::tan(a[l]);
      tw = _mm512_load_pd(t);
    }
    const W len2 = dot8(sx, sy, sz, sx, sy, sz);
    const W sn = dot8(sx, sy, sz, nx, ny, nz);
    const W px = fnma8(sn, nx, sx), py = fnma8(sn, ny, sy), pz = fnma8(sn, nz, sz);
    const W ux = fma8(tw, fms8(ny, pz, mul8(nz, py)), px);
    const W uy = fma8(tw, fms8(nz, px, mul8(nx, pz)), py);
    const W uz = fma8(tw, fms8(nx, py, mul8(ny, px)), pz);
    const W q2 = dot8(ux, uy, uz, ux, uy, uz);
    const M keep =
        _mm512_cmp_pd_mask(len2, zero, _CMP_NEQ_OQ) & _mm512_cmp_pd_mask(q2, zero, _CMP_NEQ_OQ);
    const W scale = _mm512_maskz_mov_pd(keep, sqrt8(_mm512_div_pd(len2, q2)));
    const W sox = mul8(ux, scale), soy = mul8(uy, scale), soz = mul8(uz, scale);

    // Tangential spring with Coulomb slip.
    W spx = add8(sox, dsx), spy = add8(soy, dsy), spz = add8(soz, dsz);
    W ftx = mul8(kt, spx), fty = mul8(kt, spy), ftz = mul8(kt, spz);
    const W limit = mul8(mu, _mm512_abs_pd(fn_total));
    const W f2 = dot8(ftx, fty, ftz, ftx, fty, ftz);
    const W e_old = mul8(mul8(half, kt), dot8(sox, soy, soz, sox, soy, soz));
    const M slip = _mm512_cmp_pd_mask(f2, mul8(limit, limit), _CMP_GT_OQ);
    if (slip) {
      const W cap = _mm512_mask_blend_pd(slip, one, _mm512_div_pd(limit, sqrt8(f2)));
      ftx = mul8(ftx, cap);
      fty = mul8(fty, cap);
      ftz = mul8(ftz, cap);
      const W inv_kt = _mm512_div_pd(one, kt);
      spx = _mm512_mask_blend_pd(slip, spx, mul8(ftx, inv_kt));
      spy = _mm512_mask_blend_pd(slip, spy, mul8(fty, inv_kt));
      spz = _mm512_mask_blend_pd(slip, spz, mul8(ftz, inv_kt));
    }
    const W work =
        mul8(half, dot8(fma8(kt, sox, ftx), fma8(kt, soy, fty), fma8(kt, soz, ftz), dsx, dsy, dsz));
    const W diss = sub8(work, fms8(mul8(half, kt), dot8(spx, spy, spz, spx, spy, spz), e_old));
    diss_s = add8(diss_s, _mm512_maskz_mov_pd(slip, diss));
    diss_t = add8(diss_t, _mm512_maskz_mov_pd(M(~slip), diss));

    // Force on i from j, torques with the contact point in the middle of the overlap.
    const W fx = fnma8(fn_total, nx, ftx), fy = fnma8(fn_total, ny, fty),
            fz = fnma8(fn_total, nz, ftz);
    const W nfx = fms8(ny, fz, mul8(nz, fy)), nfy = fms8(nz, fx, mul8(nx, fz)),
            nfz = fms8(nx, fy, mul8(ny, fx));
    mxz = fma8(fx, dz, mxz);
    mzz = fma8(fz, dz, mzz);
    diss_n = fma8(mul8(sub8(fn_spring, fn_total), vr), dt, diss_n);

    // Stored state: spring, fn_dashpot | branch (from the touch record), birth time kept.
    V out[8];
    scatter_rows(spx, spy, spz, fn_dashpot, out);
    for (int l = 0; l < 8; ++l) {
      _mm256_storeu_pd(S[l], out[l]);
      _mm256_storeu_pd(S[l] + 4,
                       _mm256_blend_pd(_mm256_loadu_pd(D[l]), _mm256_loadu_pd(S[l] + 4), 0x8));
    }
    // Forces and torques, lane by lane in contact order (lanes may share a particle).
    V F[8], TI[8], TJ[8];
    scatter_rows(fx, fy, fz, zero, F);
    scatter_rows(mul8(arm_i, nfx), mul8(arm_i, nfy), mul8(arm_i, nfz), zero, TI);
    scatter_rows(mul8(arm_j, nfx), mul8(arm_j, nfy), mul8(arm_j, nfz), zero, TJ);
    for (int l = 0; l < 8; ++l) {
      _mm256_store_pd(FA[l], add(_mm256_load_pd(FA[l]), F[l]));
      _mm256_store_pd(FA[l] + 4, add(_mm256_load_pd(FA[l] + 4), TI[l]));
      _mm256_store_pd(FB[l], sub(_mm256_load_pd(FB[l]), F[l]));
      _mm256_store_pd(FB[l] + 4, add(_mm256_load_pd(FB[l] + 4), TJ[l]));
    }
  }
  y.moment_xz += _mm512_reduce_add_pd(mxz);
  y.moment_zz += _mm512_reduce_add_pd(mzz);
  y.dissipated_normal += _mm512_reduce_add_pd(diss_n);
  y.dissipated_tangential += _mm512_reduce_add_pd(diss_t);
  y.dissipated_sliding += _mm512_reduce_add_pd(diss_s);
  return n8;
}

__attribute__((target("avx512f,avx512dq,avx512vl,avx2,fma"))) std::size_t
touches_avx512(const PairScan& q, std::size_t k, std::size_t k_end, Touch* touches, std::size_t& m,
               std::size_t m_stop) {
  const W lx = _mm512_set1_pd(q.lx), ly = _mm512_set1_pd(q.ly), lz = _mm512_set1_pd(q.lz);
  const W hx = _mm512_set1_pd(0.5 * q.lx), hy = _mm512_set1_pd(0.5 * q.ly),
          hz = _mm512_set1_pd(0.5 * q.lz);
  const W nhx = _mm512_set1_pd(-(0.5 * q.lx)), nhy = _mm512_set1_pd(-(0.5 * q.ly)),
          nhz = _mm512_set1_pd(-(0.5 * q.lz));
  const W offset = _mm512_set1_pd(q.offset);
  const double* x = q.position;
  for (; k + 8 <= k_end && m < m_stop; k += 8) {
    const __m256i iv = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(q.first + k));
    const __m256i jv = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(q.second + k));
    const __m256i sv = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(q.slots + k));
    const __m256i i3 = _mm256_add_epi32(_mm256_add_epi32(iv, iv), iv);
    const __m256i j3 = _mm256_add_epi32(_mm256_add_epi32(jv, jv), jv);
    W dx = sub8(_mm512_i32gather_pd(j3, x, 8), _mm512_i32gather_pd(i3, x, 8));
    W dy = sub8(_mm512_i32gather_pd(j3, x + 1, 8), _mm512_i32gather_pd(i3, x + 1, 8));
    W dz = sub8(_mm512_i32gather_pd(j3, x + 2, 8), _mm512_i32gather_pd(i3, x + 2, 8));
    // touches_avx2's minimum image with masked subtractions (the same results lane by lane).
    M c = _mm512_cmp_pd_mask(dz, hz, _CMP_GT_OQ);
    dz = _mm512_mask_sub_pd(dz, c, dz, lz);
    dx = _mm512_mask_sub_pd(dx, c, dx, offset);
    c = _mm512_cmp_pd_mask(dz, nhz, _CMP_LT_OQ);
    dz = _mm512_mask_add_pd(dz, c, dz, lz);
    dx = _mm512_mask_add_pd(dx, c, dx, offset);
    for (int round = 0; round < 2; ++round)
      dx = _mm512_mask_sub_pd(dx, _mm512_cmp_pd_mask(dx, hx, _CMP_GT_OQ), dx, lx);
    for (int round = 0; round < 2; ++round)
      dx = _mm512_mask_add_pd(dx, _mm512_cmp_pd_mask(dx, nhx, _CMP_LT_OQ), dx, lx);
    c = _mm512_cmp_pd_mask(dy, hy, _CMP_GT_OQ);
    dy = _mm512_mask_sub_pd(dy, c, dy, ly);
    c = _mm512_cmp_pd_mask(dy, nhy, _CMP_LT_OQ);
    dy = _mm512_mask_add_pd(dy, c, dy, ly);
    const W r2 = add8(add8(mul8(dx, dx), mul8(dy, dy)), mul8(dz, dz));
    const W rs = add8(_mm512_i32gather_pd(iv, q.radius, 8), _mm512_i32gather_pd(jv, q.radius, 8));
    const int touch = int(_mm512_cmp_pd_mask(r2, mul8(rs, rs), _CMP_LT_OQ));
    const int in_contact = ~_mm256_movemask_ps(_mm256_castsi256_ps(sv)) & 0xff;
    if (touch != in_contact)
      break; // a contact forms or breaks in this group: the four-lane scan and the scalar code
    if (!touch)
      continue;
    V rows[8];
    scatter_rows(dx, dy, dz, r2, rows);
    alignas(32) std::uint32_t I[8], J[8], S[8];
    _mm256_store_si256(reinterpret_cast<__m256i*>(I), iv);
    _mm256_store_si256(reinterpret_cast<__m256i*>(J), jv);
    _mm256_store_si256(reinterpret_cast<__m256i*>(S), sv);
    for (int l = 0; l < 8; ++l) { // every lane written, the touching ones kept
      Touch& e = touches[m];
      _mm256_storeu_pd(e.d.data(), rows[l]);
      e.i = I[l];
      e.j = J[l];
      e.slot = S[l];
      m += std::size_t((touch >> l) & 1);
    }
  }
  return k;
}

__attribute__((target("avx2,fma"))) std::size_t touches_avx2(const PairScan& q, std::size_t k,
                                                             std::size_t k_end, Touch* touches,
                                                             std::size_t& m, std::size_t m_stop) {
  const V lx = _mm256_set1_pd(q.lx), ly = _mm256_set1_pd(q.ly), lz = _mm256_set1_pd(q.lz);
  const V hx = _mm256_set1_pd(0.5 * q.lx), hy = _mm256_set1_pd(0.5 * q.ly),
          hz = _mm256_set1_pd(0.5 * q.lz);
  const V nhx = _mm256_set1_pd(-(0.5 * q.lx)), nhy = _mm256_set1_pd(-(0.5 * q.ly)),
          nhz = _mm256_set1_pd(-(0.5 * q.lz));
  const V offset = _mm256_set1_pd(q.offset);
  const double* x = q.position;
  for (; k + 4 <= k_end && m < m_stop; k += 4) {
    const __m128i iv = _mm_loadu_si128(reinterpret_cast<const __m128i*>(q.first + k));
    const __m128i jv = _mm_loadu_si128(reinterpret_cast<const __m128i*>(q.second + k));
    const __m128i sv = _mm_loadu_si128(reinterpret_cast<const __m128i*>(q.slots + k));
    const std::uint32_t *fi = q.first + k, *sj = q.second + k;
    V ix, iy, iz, jx, jy, jz, unused;
    transpose(load_xyz(x + 3 * std::size_t(fi[0])), load_xyz(x + 3 * std::size_t(fi[1])),
              load_xyz(x + 3 * std::size_t(fi[2])), load_xyz(x + 3 * std::size_t(fi[3])), ix, iy,
              iz, unused);
    transpose(load_xyz(x + 3 * std::size_t(sj[0])), load_xyz(x + 3 * std::size_t(sj[1])),
              load_xyz(x + 3 * std::size_t(sj[2])), load_xyz(x + 3 * std::size_t(sj[3])), jx, jy,
              jz, unused);
    V dx = sub(jx, ix);
    V dy = sub(jy, iy);
    V dz = sub(jz, iz);
    // Box::minimum_image_inside: z (with the offset), then x (at most twice each way: |dx| < 2
    // L_x after the offset), then y.
    V c = _mm256_cmp_pd(dz, hz, _CMP_GT_OQ);
    dz = sub(dz, _mm256_and_pd(c, lz));
    dx = sub(dx, _mm256_and_pd(c, offset));
    c = _mm256_cmp_pd(dz, nhz, _CMP_LT_OQ);
    dz = add(dz, _mm256_and_pd(c, lz));
    dx = add(dx, _mm256_and_pd(c, offset));
    for (int round = 0; round < 2; ++round)
      dx = sub(dx, _mm256_and_pd(_mm256_cmp_pd(dx, hx, _CMP_GT_OQ), lx));
    for (int round = 0; round < 2; ++round)
      dx = add(dx, _mm256_and_pd(_mm256_cmp_pd(dx, nhx, _CMP_LT_OQ), lx));
    c = _mm256_cmp_pd(dy, hy, _CMP_GT_OQ);
    dy = sub(dy, _mm256_and_pd(c, ly));
    c = _mm256_cmp_pd(dy, nhy, _CMP_LT_OQ);
    dy = add(dy, _mm256_and_pd(c, ly));
    const V r2 = add(add(mul(dx, dx), mul(dy, dy)), mul(dz, dz));
    const double* radius = q.radius;
    const V rs = add(_mm256_setr_pd(radius[fi[0]], radius[fi[1]], radius[fi[2]], radius[fi[3]]),
                     _mm256_setr_pd(radius[sj[0]], radius[sj[1]], radius[sj[2]], radius[sj[3]]));
    const int touch = _mm256_movemask_pd(_mm256_cmp_pd(r2, mul(rs, rs), _CMP_LT_OQ));
    const int in_contact = ~_mm_movemask_ps(_mm_castsi128_ps(sv)) & 0xf;
    if (touch != in_contact)
      break; // a contact forms or breaks in this group: the caller's scalar code
    if (!touch)
      continue;
    V q0, q1, q2, q3;
    transpose(dx, dy, dz, r2, q0, q1, q2, q3);
    const V rows[4] = {q0, q1, q2, q3};
    alignas(16) std::uint32_t I[4], J[4], S[4];
    _mm_store_si128(reinterpret_cast<__m128i*>(I), iv);
    _mm_store_si128(reinterpret_cast<__m128i*>(J), jv);
    _mm_store_si128(reinterpret_cast<__m128i*>(S), sv);
    for (int l = 0; l < 4; ++l) { // every lane written, the touching ones kept
      Touch& e = touches[m];
      _mm256_storeu_pd(e.d.data(), rows[l]);
      e.i = I[l];
      e.j = J[l];
      e.slot = S[l];
      m += std::size_t((touch >> l) & 1);
    }
  }
  return k;
}

} // namespace enduring::dem::kernel

#endif
