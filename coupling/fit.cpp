#include "coupling/fit.hpp"

#include "common/error.hpp"
#include "common/hdf5.hpp"
#include "common/schedule.hpp"
#include "common/stress.hpp"
#include "coupling/law_prm.hpp"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <array>
#include <cmath>
#include <complex>
#include <iomanip>
#include <sstream>
#include <tuple>

namespace enduring::law {

namespace {

using cd = std::complex<double>;
using Vec6c = Eigen::Matrix<cd, 6, 1>;
using Mat6c = Eigen::Matrix<cd, 6, 6>;
constexpr double inf = std::numeric_limits<double>::infinity();
constexpr double nan = std::numeric_limits<double>::quiet_NaN();

std::string show(double v, int precision = 6) {
  std::ostringstream o;
  o.precision(precision);
  o << v;
  return o.str();
}

// ------------------------------------------------------------- exact integrals in age

/// phi1(z) = (e^z - 1)/z, accurate near 0.
cd phi1(cd z) {
  if (std::abs(z) < 1e-3)
    return 1.0 + z * (0.5 + z * (1.0 / 6 + z * (1.0 / 24 + z / 120.0)));
  return (std::exp(z) - 1.0) / z;
}

/// E1(z, h) = int_0^h e^{z u} du (h may be infinite when Re z < 0).
cd E1(cd z, double h) {
  return std::isinf(h) ? -1.0 / z : h * phi1(z * h);
}

/// int_0^h e^{-x (h - v)} e^{-y v} dv = e^{-x h} E1(x - y, h) = e^{-y h} E1(y - x, h), in the
/// form whose exponential does not overflow (finite h).
cd decayed(cd x, cd y, double h) {
  return (x - y).real() <= 0.0 ? std::exp(-x * h) * E1(x - y, h) : std::exp(-y * h) * E1(y - x, h);
}

/// G(a, b, h) = int_0^h e^{a u} E1(b - a, u) du = (E1(b, h) - E1(a, h))/(b - a), the divided
/// difference h^2 exp[h a, h b, 0]: the (0, 2) entry of exp(h [[a, 1, 0], [0, b, 1], [0, 0, 0]])
/// (scaling and squaring, no cancellation when a ~ b or a, b ~ 0). Infinite h: 1/(a b).
cd G2(cd a, cd b, double h) {
  if (std::isinf(h))
    return 1.0 / (a * b);
  if (std::abs(b - a) * h > 0.05) // well separated: the quotient loses < 1e-13
    return (E1(b, h) - E1(a, h)) / (b - a);
  Eigen::Matrix3cd T = Eigen::Matrix3cd::Zero();
  T(0, 0) = h * a;
  T(1, 1) = h * b;
  T(0, 1) = T(1, 2) = h;
  const double norm = T.cwiseAbs().rowwise().sum().maxCoeff();
  int squarings = norm > 0.5 ? static_cast<int>(std::ceil(std::log2(norm / 0.5))) : 0;
  T /= std::ldexp(1.0, squarings);
  Eigen::Matrix3cd term = Eigen::Matrix3cd::Identity(), sum = term;
  for (int k = 1; k <= 16; ++k) { // ||T|| <= 0.5: remainder below 0.5^17/17! ~ 2e-20
    term = (term * T) / double(k);
    sum += term;
  }
  for (int s = 0; s < squarings; ++s)
    sum = sum * sum;
  return sum(0, 2);
}

// ------------------------------------------------------------------- steady spectrum

/// What the steady state needs: per-bin rates (full partition), the formation rate, the
/// stretching and the cohort spin (zero for Green-Naghdi) and the unit stiffnesses.
struct SteadyInputs {
  const AgePartition* partition = nullptr;
  std::vector<double> rg, rs; ///< population and stress rates per bin
  double nu = 0.0;            ///< formation rate [contacts / volume / time]
  double gd = 0.0;            ///< gamma_dot_eq (the onset stress scales with it)
  Mat3 D = Mat3::Zero(), W = Mat3::Zero();
  const std::vector<Mat6>* G = nullptr; ///< nullptr: populations and mean ages only
  /// Strain-age stiffness (docs/theory.md 3.3c): gamma_r > 0, G[j] is the map of stiffness bin j
  /// (stiffness age gamma_dot_eq a / gamma_r); 0: G[k] is age bin k's.
  double strain_rate = 0.0;
  /// Unloading per unit strain U_j per stiffness bin (docs/theory.md 3.3d; empty: none): a piece
  /// in stiffness bin j loses stress at U_j gamma_dot_eq on top of its age bin's rate.
  std::vector<double> unloading;
};

/// The age bins cut at the stiffness-bin edges of a strain-age stiffness (docs/theory.md 3.3c):
/// in steady shear a contact of age a has the stiffness age a gamma_dot_eq/gamma_r, so stiffness
/// edge e lies at age e gamma_r/gamma_dot_eq. Every piece has one age bin (its rates) and one
/// stiffness bin (its map); without a strain-age stiffness the pieces are the age bins.
struct Refinement {
  AgePartition partition;
  std::vector<std::size_t> age_bin, stiffness_bin;
  bool identity = true;
};

Refinement refinement_of(const AgePartition& part, double gd, double strain_rate) {
  Refinement r;
  const std::size_t K = part.size();
  if (!(strain_rate > 0.0) || !(gd > 0.0)) {
    r.partition = part;
    for (std::size_t k = 0; k < K; ++k) {
      r.age_bin.push_back(k);
      r.stiffness_bin.push_back(k);
    }
    return r;
  }
  r.identity = false;
  const double to_age = strain_rate / gd;
  std::vector<double> edges;
  for (std::size_t k = 0; k + 1 < K; ++k) {
    edges.push_back(part.upper(k));
    edges.push_back(part.upper(k) * to_age);
  }
  std::sort(edges.begin(), edges.end());
  std::vector<double> unique; // edges closer than 1e-12 relative are one (no sliver pieces)
  for (double e : edges)
    if (unique.empty() || e > unique.back() * (1.0 + 1e-12))
      unique.push_back(e);
  r.partition = AgePartition(unique);
  for (std::size_t s = 0; s < r.partition.size(); ++s) {
    const double lo = r.partition.lower(s), hi = r.partition.upper(s);
    const double mid = std::isfinite(hi) ? 0.5 * (lo + hi) : 2.0 * lo + 1.0;
    r.age_bin.push_back(part.bin_of(mid));
    r.stiffness_bin.push_back(part.bin_of(mid / to_age));
  }
  return r;
}

/// The inputs of the pieces: each piece has its age bin's rates and its stiffness bin's map.
SteadyInputs refined_inputs(const SteadyInputs& in, const Refinement& r,
                            std::vector<Mat6>* G_pieces) {
  SteadyInputs out = in;
  out.partition = &r.partition;
  out.strain_rate = 0.0;
  const std::size_t P = r.age_bin.size();
  out.rg.resize(P);
  out.rs.resize(P);
  for (std::size_t s = 0; s < P; ++s) {
    out.rg[s] = in.rg[r.age_bin[s]];
    out.rs[s] = in.rs[r.age_bin[s]];
    if (!in.unloading.empty())
      out.rs[s] += in.gd * in.unloading[r.stiffness_bin[s]];
  }
  out.unloading.clear();
  if (in.G && G_pieces) {
    G_pieces->resize(P);
    for (std::size_t s = 0; s < P; ++s)
      (*G_pieces)[s] = (*in.G)[r.stiffness_bin[s]];
    out.G = G_pieces;
  } else {
    out.G = nullptr;
  }
  return out;
}

/// Steady state, linear in the stiffness scales and the onset stress:
/// Mandel S_k = scale.block(6k, 0, 6, K) g + onset.block(6k, 0, 6, 6) vec(T_on).
struct SteadyBasis {
  std::vector<double> n, mean_age;
  Eigen::MatrixXd scale, pressure, onset; ///< pressure: the response to unit q_k
  Eigen::VectorXd viscous; ///< the contacts' viscous stress n_k E_k : D per unit eta (3.3a)
};

// Derivation (docs/theory.md "Calibration"): a contact born at age 0 carries, in its cohort's
// frame R(a) = exp(W a), the stress density s~ with ds~/da = -r_S s~ + p(a) G_k : (R^T D R),
// s~(0) = nu gamma_dot_eq T_on, population p(a) = nu exp(-int r_g); spatial s = M(a) s~ with
// M(a) = exp(Wm a) the Mandel rotation. With Wm = U diag(lambda) U^-1 every bin integral is a
// sum of complex exponentials, integrated exactly by E1 and G2.
//
// The integrals of one bin depend only on that bin's rates (per unit population at its start);
// SteadyCache keeps them and recomputes a bin only when its rates change, so a change of one
// rate (the finite differences of the fit) costs one bin, not the whole spectrum.
struct Eigenbasis {
  Mat6c U = Mat6c::Identity(), Ui = Mat6c::Identity();
  Vec6c lam = Vec6c::Zero();
  Vec6c dp = Vec6c::Zero(); ///< Ui vec(D)
};

Eigenbasis eigenbasis_of(const SteadyInputs& in) {
  Eigenbasis e;
  const Mat6 Wm = mandel::matrix_of([&](const Mat3& x) { return Mat3(in.W * x - x * in.W); });
  if (Wm.norm() > 0.0) {
    Eigen::ComplexEigenSolver<Mat6c> es(Wm.cast<cd>());
    e.U = es.eigenvectors();
    e.lam = es.eigenvalues();
    e.Ui = e.U.inverse();
  }
  e.dp = e.Ui * mandel::vec(in.D).cast<cd>();
  return e;
}

/// One bin's integrals per unit population at the bin's start.
struct BinPiece {
  double rg = nan, rs = nan; ///< the rates they were computed for
  double len = 0.0, mean_age = 0.0, decay_g = 0.0, decay_s = 0.0;
  Mat6 O = Mat6::Zero();       ///< onset stress carried at the bin's start -> bin's total
  Vec6 own = Vec6::Zero();     ///< loading inside the bin, total over the bin
  Vec6 carried = Vec6::Zero(); ///< loading inside the bin, still carried at its end
  double iso_own = 0.0, iso_carried = 0.0; ///< the same for a unit isotropic loading rate
  Vec6 visc = Vec6::Zero(); ///< int over the bin of p(a) M(a) E_k M(a)^T vec(D) da per unit p0
};

BinPiece bin_piece(const SteadyInputs& in, const Eigenbasis& e, std::size_t k) {
  const AgePartition& part = *in.partition;
  const std::size_t K = part.size();
  const double lo = part.lower(k), h = k + 1 == K ? inf : part.upper(k) - lo;
  BinPiece b;
  const double rg = b.rg = in.rg[k], rs = b.rs = in.rs[k];
  b.len = E1(-rg, h).real();
  b.mean_age = lo + G2(-rg, -rg, h).real() / b.len;
  b.decay_g = k + 1 < K ? std::exp(-rg * h) : 0.0;
  b.decay_s = k + 1 < K ? std::exp(-rs * h) : 0.0;
  Vec6c diag;
  for (int i = 0; i < 6; ++i)
    diag(i) = std::exp(e.lam(i) * lo) * E1(e.lam(i) - rs, h);
  b.O = (e.U * diag.asDiagonal() * e.Ui).real();
  if (!in.G)
    return b;
  // Isotropic loading (collisional pressure, invariant under the cohort rotation):
  // int_bin da int_lo^a e^{-r_g (b - lo)} e^{-r_S (a - b)} db, and what is left at the end.
  b.iso_own = G2(-rs, -rg, h).real();
  b.iso_carried = k + 1 < K ? decayed(rs, rg, h).real() : 0.0;
  const Mat6c H = e.Ui * (*in.G)[k].cast<cd>() * e.U;
  Vec6c c, y_end, own;
  for (int j = 0; j < 6; ++j)
    c(j) = e.dp(j) * std::exp(-e.lam(j) * lo);
  for (int i = 0; i < 6; ++i) {
    cd sum = 0.0;
    for (int j = 0; j < 6; ++j)
      sum += H(i, j) * c(j) * G2(e.lam(i) - rs, e.lam(i) - e.lam(j) - rg, h);
    own(i) = std::exp(e.lam(i) * lo) * sum;
  }
  b.own = (e.U * own).real();
  // The viscous stress (unit eta): the spatial E_k(a) = M(a) E_k M(a)^T with M(a)^T = M(-a), so
  // mode (i, j) carries e^{(lambda_i - lambda_j) a} and integrates with E1 (docs/theory.md 3.3a).
  {
    Vec6c v;
    for (int i = 0; i < 6; ++i) {
      cd sum = 0.0;
      for (int j = 0; j < 6; ++j) {
        const cd d = e.lam(i) - e.lam(j);
        sum += H(i, j) * e.dp(j) * std::exp(d * lo) * E1(d - rg, h);
      }
      v(i) = sum;
    }
    b.visc = (e.U * v).real();
  }
  if (k + 1 < K) {
    for (int j = 0; j < 6; ++j)
      y_end(j) = c(j) * decayed(rs, rg + e.lam(j), h);
    b.carried = (*in.G)[k] * (e.U * y_end).real(); // cohort frame, at the bin's end
  }
  return b;
}

/// The steady basis of the bins' pieces (cheap: products only).
SteadyBasis assemble(const SteadyInputs& in, const std::vector<BinPiece>& pieces) {
  const std::size_t K = pieces.size();
  SteadyBasis out;
  out.n.resize(K);
  out.mean_age.resize(K);
  out.onset = Eigen::MatrixXd::Zero(6 * long(K), 6);
  std::vector<double> p0(K);
  double p = in.nu, es = 1.0;
  for (std::size_t k = 0; k < K; ++k) {
    const BinPiece& b = pieces[k];
    p0[k] = p;
    out.n[k] = p * b.len;
    out.mean_age[k] = b.mean_age;
    out.onset.block(6 * long(k), 0, 6, 6) = in.nu * in.gd * es * b.O;
    p *= b.decay_g;
    es *= b.decay_s;
  }
  if (!in.G)
    return out;
  out.scale = Eigen::MatrixXd::Zero(6 * long(K), long(K));
  out.pressure = Eigen::MatrixXd::Zero(6 * long(K), long(K));
  out.viscous = Eigen::VectorXd::Zero(6 * long(K));
  for (std::size_t k = 0; k < K; ++k)
    out.viscous.segment<6>(6 * long(k)) = p0[k] * pieces[k].visc;
  Vec6 iso = Vec6::Zero(); // the loading -gamma_dot_eq I per unit q
  iso.head<3>().setConstant(-in.gd);
  for (std::size_t m = 0; m < K; ++m) {
    out.scale.block(6 * long(m), long(m), 6, 1) = p0[m] * pieces[m].own;
    out.pressure.block(6 * long(m), long(m), 6, 1) = p0[m] * pieces[m].iso_own * iso;
    const Vec6 iso_carried = pieces[m].iso_carried * iso;
    double f = p0[m];
    for (std::size_t k = m + 1; k < K; ++k) {
      out.scale.block(6 * long(k), long(m), 6, 1) = f * (pieces[k].O * pieces[m].carried);
      out.pressure.block(6 * long(k), long(m), 6, 1) = f * (pieces[k].O * iso_carried);
      f *= pieces[k].decay_s;
    }
  }
  return out;
}

/// The basis of the pieces summed back onto the age bins (rows) and, for the stiffness columns,
/// onto the stiffness bins; the collisional pressure columns onto the age bins (q_k is per age).
SteadyBasis collapse(const SteadyBasis& b, const Refinement& r, std::size_t K, bool with_G) {
  SteadyBasis out;
  const std::size_t P = r.age_bin.size();
  out.n.assign(K, 0.0);
  out.mean_age.assign(K, 0.0);
  out.onset = Eigen::MatrixXd::Zero(6 * long(K), 6);
  for (std::size_t s = 0; s < P; ++s) {
    const std::size_t k = r.age_bin[s];
    out.n[k] += b.n[s];
    out.mean_age[k] += b.n[s] * b.mean_age[s];
    out.onset.block(6 * long(k), 0, 6, 6) += b.onset.block(6 * long(s), 0, 6, 6);
  }
  for (std::size_t k = 0; k < K; ++k)
    out.mean_age[k] = out.n[k] > 0.0 ? out.mean_age[k] / out.n[k] : 0.0;
  if (!with_G)
    return out;
  out.scale = Eigen::MatrixXd::Zero(6 * long(K), long(K));
  out.pressure = Eigen::MatrixXd::Zero(6 * long(K), long(K));
  out.viscous = Eigen::VectorXd::Zero(6 * long(K));
  for (std::size_t s = 0; s < P; ++s) {
    const long row = 6 * long(r.age_bin[s]);
    out.viscous.segment<6>(row) += b.viscous.segment<6>(6 * long(s));
    for (std::size_t m = 0; m < P; ++m) {
      out.scale.block(row, long(r.stiffness_bin[m]), 6, 1) +=
          b.scale.block(6 * long(s), long(m), 6, 1);
      out.pressure.block(row, long(r.age_bin[m]), 6, 1) +=
          b.pressure.block(6 * long(s), long(m), 6, 1);
    }
  }
  return out;
}

/// Steady bases of one shear rate for changing rates (the structure of in fixed: the partition,
/// the shear rate and the unit stiffness maps). With a strain-age stiffness the integrals are
/// those of the pieces of refinement_of, summed back by collapse.
class SteadyCache {
public:
  explicit SteadyCache(const SteadyInputs& in)
      : e_(eigenbasis_of(in)),
        r_(refinement_of(*in.partition, in.gd,
                         in.G || !in.unloading.empty() ? in.strain_rate : 0.0)) {}
  SteadyBasis basis(const SteadyInputs& in) {
    if (r_.identity)
      return pieces_basis(in);
    const SteadyInputs sub = refined_inputs(in, r_, &G_);
    return collapse(pieces_basis(sub), r_, in.partition->size(), in.G != nullptr);
  }

private:
  SteadyBasis pieces_basis(const SteadyInputs& in) {
    pieces_.resize(in.partition->size());
    for (std::size_t k = 0; k < pieces_.size(); ++k)
      if (!(pieces_[k].rg == in.rg[k] && pieces_[k].rs == in.rs[k]))
        pieces_[k] = bin_piece(in, e_, k);
    return assemble(in, pieces_);
  }
  Eigenbasis e_;
  Refinement r_;
  std::vector<Mat6> G_; ///< the pieces' maps
  std::vector<BinPiece> pieces_;
};

SteadyBasis steady_basis(const SteadyInputs& in) {
  SteadyCache cache(in);
  return cache.basis(in);
}

Mat3 simple_shear_L(double rate) {
  Mat3 L = Mat3::Zero();
  L(0, 2) = rate;
  return L;
}

/// The inputs for parameters p at shear rate gamma_dot (p need not be valid).
SteadyInputs inputs_of(const Parameters& p, double rate, const std::vector<Mat6>* G) {
  SteadyInputs in;
  in.partition = &p.partition;
  const Mat3 L = simple_shear_L(rate);
  in.D = sym(L);
  in.W = p.objective_rate == ObjectiveRate::jaumann ? skew(L) : Mat3::Zero();
  in.gd = equivalent_shear_rate(in.D, p.shear_rate_min);
  in.nu = p.formation_rate(in.gd);
  const std::size_t K = p.bins(), ns = p.short_bins();
  in.rg.resize(K);
  in.rs.resize(K);
  for (std::size_t k = 0; k < K; ++k) {
    in.rg[k] = k < ns ? p.population_rate_at(k, in.gd) : in.gd / p.c_s;
    in.rs[k] = k < ns ? p.stress_rate_at(k, in.gd) : in.gd / p.c_S_value();
  }
  in.G = G;
  in.strain_rate = p.stiffness_strain_rate;
  if (p.stiffness_strain_rate > 0.0)
    in.unloading = p.unloading_per_strain;
  return in;
}

SteadySpectrum spectrum_of(const Parameters& p, double rate, const std::vector<Mat6>& G) {
  const SteadyInputs in = inputs_of(p, rate, &G);
  const SteadyBasis b = steady_basis(in);
  const std::size_t K = p.bins();
  Eigen::VectorXd g(static_cast<Eigen::Index>(K)), q(static_cast<Eigen::Index>(K));
  for (std::size_t k = 0; k < K; ++k) {
    g(long(k)) = p.stiffness_scale_at(k, in.gd);
    q(long(k)) = p.pressure_rate_of(k);
  }
  const Eigen::VectorXd v = b.scale * g + b.pressure * q + b.onset * mandel::vec(p.onset_stress) +
                            p.viscosity * b.viscous;
  SteadySpectrum s;
  s.n = b.n;
  s.mean_age = b.mean_age;
  for (std::size_t k = 0; k < K; ++k)
    s.S.push_back(mandel::mat(v.segment<6>(6 * long(k))));
  return s;
}

std::vector<Mat6> unit_stiffness_of(Parameters p) {
  p.stiffness_scale.assign(p.bins(), 1.0);
  p.stiffness_scale_fast.clear();
  const Law law(p);
  std::vector<Mat6> G;
  for (std::size_t k = 0; k < p.bins(); ++k)
    G.push_back(law.stiffness(k));
  return G;
}

// ------------------------------------------------------------------------- fabric

int pair_index(int i, int j) {
  if (i > j)
    std::swap(i, j);
  if (i == j)
    return i;
  return i == 1 ? 3 : (j == 2 ? 4 : 5); // (1,2) -> 3, (0,2) -> 4, (0,1) -> 5
}

/// The fabric turned by R: <n n> -> R <n n> R^T, <n n n n> likewise.
Fabric rotate(const Fabric& f, const Mat3& R) {
  Fabric out;
  out.nn = sym(Mat3(R * f.nn * R.transpose()));
  const Mat6 M = mandel::rotation(R);
  const Mat6 N = M * f.nnnn_mandel() * M.transpose();
  for (int m = 0; m < 15; ++m) {
    const char* o = Fabric::nnnn_order[m];
    const int I = pair_index(o[0] - 'x', o[1] - 'x'), J = pair_index(o[2] - 'x', o[3] - 'x');
    const double w = (I >= 3 ? mandel::sqrt2 : 1.0) * (J >= 3 ? mandel::sqrt2 : 1.0);
    out.nnnn[std::size_t(m)] = N(I, J) / w;
  }
  return out;
}

Mat3 cohort_rotation(ObjectiveRate rate, double shear_rate, double age) {
  if (rate != ObjectiveRate::jaumann)
    return Mat3::Identity();
  return spin_rotation(skew(simple_shear_L(shear_rate)), age);
}

// ------------------------------------------------------- oscillatory linear response

// Derivation (docs/theory.md 10.6): a strain gamma_hat e^{i w t} superposed on the steady state
// at gamma_dot_ref loads a contact of bin m at kappa_m i w gamma_hat e^{i w t}, kappa_m = half
// the (xz, xz) Mandel entry of the bin's stiffness turned to the spatial frame by the cohort
// rotation at the bin's mean age. The oscillating stress density of age a, s(a) e^{i w t}, obeys
// ds/da = -(r_S + i w) s + p(a) kappa i w (the steady equation with r_S -> r_S + i w and no
// spin: the strain amplitude is small), s(0) = 0 (the onset stress and the rate-dependent long-
// age rates follow |gamma_dot|, whose harmonics are even: nothing at w). So the bins integrate
// exactly as in the steady state: own part G2(-(r_S + i w), -r_g, h), carried part
// decayed(r_S + i w, r_g, h) passing through later bins with E1(-(r_S + i w), h).

/// Per unit stiffness scale of each bin: its contribution to G* = G' + i G''.
Eigen::VectorXcd modulus_basis(const Parameters& q, const std::vector<Mat6>& G, double rate,
                               double period) {
  // With a strain-age stiffness (3.3c) the same over the pieces of refinement_of (the stiffness
  // age of the steady state at the reference rate), each piece's column its stiffness bin's.
  const SteadyInputs age_in = inputs_of(q, rate, nullptr);
  const Refinement r = refinement_of(q.partition, age_in.gd, q.stiffness_strain_rate);
  const SteadyInputs in = refined_inputs(age_in, r, nullptr);
  const SteadyBasis b = steady_basis(in);
  const AgePartition& part = r.partition;
  const std::size_t K = part.size();
  const double w = 2.0 * 3.14159265358979323846 / period;
  const cd iw(0.0, w);
  std::vector<double> p0(K), h(K);
  double pop = in.nu;
  for (std::size_t k = 0; k < K; ++k) {
    p0[k] = pop;
    h[k] = k + 1 == K ? inf : part.upper(k) - part.lower(k);
    pop *= k + 1 < K ? std::exp(-in.rg[k] * h[k]) : 0.0;
  }
  Eigen::VectorXcd out = Eigen::VectorXcd::Zero(long(q.bins()));
  for (std::size_t m = 0; m < K; ++m) {
    const Mat6 M = mandel::rotation(cohort_rotation(q.objective_rate, rate, b.mean_age[m]));
    const long col = long(r.stiffness_bin[m]);
    const double kappa = 0.5 * (M * G[r.stiffness_bin[m]] * M.transpose())(4, 4);
    const cd s = in.rs[m] + iw, load = p0[m] * kappa * iw;
    out(col) += load * G2(-s, cd(-in.rg[m]), h[m]);
    if (m + 1 == K)
      continue;
    cd f = load * decayed(s, cd(in.rg[m]), h[m]);
    for (std::size_t k = m + 1; k < K && std::abs(f) > 0.0; ++k) {
      const cd sk = in.rs[k] + iw;
      out(col) += f * E1(-sk, h[k]);
      f *= k + 1 < K ? std::exp(-sk * h[k]) : cd(0.0);
    }
  }
  return out;
}

/// Per unit contact viscosity eta: its contribution to G*, i w eta_eff with eta_eff = sum_m
/// n_m kappa_m (kappa_m of the bin's unit map turned by the cohort rotation at its mean age, as
/// the stiffness; docs/theory.md 10.6): the dashpots follow the strain rate instantly.
cd viscous_modulus_basis(const Parameters& q, const std::vector<Mat6>& G, double rate,
                         double period) {
  const SteadyInputs age_in = inputs_of(q, rate, nullptr);
  const Refinement r = refinement_of(q.partition, age_in.gd, q.stiffness_strain_rate);
  const SteadyBasis b = steady_basis(refined_inputs(age_in, r, nullptr));
  const double w = 2.0 * 3.14159265358979323846 / period;
  double eta = 0.0;
  for (std::size_t m = 0; m < r.partition.size(); ++m) {
    const Mat6 M = mandel::rotation(cohort_rotation(q.objective_rate, rate, b.mean_age[m]));
    eta += b.n[m] * 0.5 * (M * G[r.stiffness_bin[m]] * M.transpose())(4, 4);
  }
  return cd(0.0, w * eta);
}

// ------------------------------------------------------------------ statistics

/// The normal quantile at probability q in (0, 1) (Newton on erf).
double normal_quantile(double q) {
  double z = 0.0;
  for (int it = 0; it < 60; ++it) {
    const double f = 0.5 * std::erfc(-z / std::sqrt(2.0)) - q;
    const double df = std::exp(-0.5 * z * z) / std::sqrt(2.0 * M_PI);
    const double step = f / df;
    z -= std::clamp(step, -1.0, 1.0);
    if (std::abs(step) < 1e-14)
      break;
  }
  return z;
}

bool usable(double v, double s) {
  return std::isfinite(v) && std::isfinite(s) && s > 0.0;
}

/// Standard error of a measured breakage rate: the run file's, else Poisson from the counts
/// (at least one break) over the exposure.
double hazard_sigma(const CalibrationRun& r, std::size_t k) {
  const double s = r.hazard_error[k];
  if (std::isfinite(s) && s > 0.0)
    return s;
  if (k < r.exposure.size() && r.exposure[k] > 0.0)
    return std::sqrt(std::max(r.breaks[k], 1.0)) / r.exposure[k];
  return nan;
}

/// Symmetric tensor component c (xx, yy, zz, yz, xz, xy) and its Mandel factor.
constexpr int comp_i[6] = {0, 1, 2, 1, 0, 0}, comp_j[6] = {0, 1, 2, 2, 2, 1};
const char* const comp_name[6] = {"xx", "yy", "zz", "yz", "xz", "xy"};
double mandel_factor(int c) {
  return c < 3 ? 1.0 : 1.0 / mandel::sqrt2;
}

/// The onset rays E_r (flow frame): onset = -sum t_r E_r with t_r >= 0 is compressive.
std::vector<Mat3> onset_rays() {
  const Vec3 x(1, 0, 0), y(0, 1, 0), z(0, 0, 1);
  const Vec3 plus = (x + z) / std::sqrt(2.0), minus = (x - z) / std::sqrt(2.0);
  std::vector<Mat3> rays;
  for (const Vec3& n : {x, y, z, plus, minus})
    rays.push_back(n * n.transpose());
  return rays;
}

/// A with its nonzero columns scaled to unit norm; scale: the columns' norms (0 for a zero one).
Eigen::MatrixXd unit_columns(const Eigen::MatrixXd& A, Eigen::VectorXd& scale) {
  scale.resize(A.cols());
  Eigen::MatrixXd As = A;
  for (long j = 0; j < A.cols(); ++j) {
    scale(j) = A.col(j).norm();
    if (scale(j) > 0.0)
      As.col(j) /= scale(j);
  }
  return As;
}

/// The null space of the rows `rows` of G restricted to the columns cols (an orthonormal basis,
/// cols.size() x (cols.size() - rank); the identity without rows).
Eigen::MatrixXd null_space_on(const Eigen::MatrixXd& G, const std::vector<int>& rows,
                              const std::vector<int>& cols) {
  const long n = long(cols.size());
  if (rows.empty() || n == 0)
    return Eigen::MatrixXd::Identity(n, n);
  Eigen::MatrixXd Geq(long(rows.size()), n);
  for (std::size_t i = 0; i < rows.size(); ++i)
    for (std::size_t j = 0; j < cols.size(); ++j)
      Geq(long(i), long(j)) = G(rows[i], cols[j]);
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(Geq, Eigen::ComputeFullV);
  svd.setThreshold(1e-12);
  return svd.matrixV().rightCols(n - svd.rank());
}

/// Least squares on the given columns only (the rest 0), with the rows `equal` of G held as
/// equalities G_i x = 0 (the flow-curve constraints that bind, docs/theory.md 10.7).
Eigen::VectorXd solve_on(const Eigen::MatrixXd& A, const Eigen::VectorXd& b,
                         const std::vector<int>& cols, const Eigen::MatrixXd* G = nullptr,
                         const std::vector<int>& equal = {}) {
  Eigen::VectorXd x = Eigen::VectorXd::Zero(A.cols());
  if (cols.empty())
    return x;
  Eigen::MatrixXd Ap(A.rows(), long(cols.size()));
  for (std::size_t i = 0; i < cols.size(); ++i)
    Ap.col(long(i)) = A.col(cols[i]);
  Eigen::VectorXd z;
  if (G && !equal.empty()) {
    const Eigen::MatrixXd Z = null_space_on(*G, equal, cols);
    z = Eigen::VectorXd::Zero(long(cols.size()));
    if (Z.cols() > 0)
      z = Z * (Ap * Z).colPivHouseholderQr().solve(b);
  } else
    z = Ap.colPivHouseholderQr().solve(b);
  for (std::size_t i = 0; i < cols.size(); ++i)
    x(cols[i]) = z(long(i));
  return x;
}

} // namespace

// ------------------------------------------------------------------------- public

double Residual::per_dof() const {
  const long dof = long(points) - long(parameters);
  return dof > 0 ? chi2 / double(dof) : nan;
}

Mat3 SteadySpectrum::total() const {
  Mat3 t = Mat3::Zero();
  for (const Mat3& s : S)
    t += s;
  return t;
}

SteadySpectrum steady_spectrum(const Parameters& p, double shear_rate) {
  p.validate();
  return spectrum_of(p, shear_rate, unit_stiffness_of(p));
}

std::vector<double> log_rates(double lo, double hi, int per_decade) {
  if (!(lo > 0.0 && hi > lo && per_decade > 0))
    throw std::invalid_argument("log_rates: 0 < lo < hi and per_decade > 0");
  const int n = std::max(1, int(std::ceil(per_decade * std::log10(hi / lo) - 1e-9)));
  std::vector<double> r;
  for (int i = 0; i <= n; ++i)
    r.push_back(lo * std::pow(hi / lo, double(i) / n));
  r.back() = hi;
  return r;
}

FlowCurve flow_curve(const Parameters& p, const std::vector<double>& rates) {
  p.validate();
  const std::vector<Mat6> G = unit_stiffness_of(p);
  FlowCurve f;
  f.rate = rates;
  for (double r : rates) {
    const Mat3 t = spectrum_of(p, r, G).total();
    f.shear.push_back(0.5 * (t(0, 2) + t(2, 0)));
    f.pressure.push_back(-t.trace() / 3.0);
  }
  f.min_shear_slope = f.min_pressure_slope = inf;
  for (std::size_t i = 0; i + 1 < rates.size(); ++i) {
    const double h = rates[i + 1] - rates[i];
    const double ss = (f.shear[i + 1] - f.shear[i]) / h,
                 sp = (f.pressure[i + 1] - f.pressure[i]) / h;
    if (ss < f.min_shear_slope) {
      f.min_shear_slope = ss;
      f.min_shear_slope_rate = rates[i];
    }
    if (sp < f.min_pressure_slope) {
      f.min_pressure_slope = sp;
      f.min_pressure_slope_rate = rates[i];
    }
  }
  auto drop = [&](const std::vector<double>& v, double& d, double& from, double& to) {
    for (std::size_t i = 0; i < v.size(); ++i)
      for (std::size_t j = i + 1; j < v.size(); ++j)
        if (v[i] != 0.0 && (v[i] - v[j]) / std::abs(v[i]) > d) {
          d = (v[i] - v[j]) / std::abs(v[i]);
          from = rates[i];
          to = rates[j];
        }
  };
  drop(f.shear, f.shear_drop, f.shear_drop_from, f.shear_drop_to);
  drop(f.pressure, f.pressure_drop, f.pressure_drop_from, f.pressure_drop_to);
  return f;
}

Eigen::VectorXd nnls(const Eigen::MatrixXd& A, const Eigen::VectorXd& b) {
  // Lawson & Hanson (1974), Ch. 23: grow the passive set P by the most violated gradient
  // component; solve the unconstrained problem on P; if a passive variable would go negative,
  // step back to the boundary and drop it. Columns are scaled to unit norm for the solves.
  const long n = A.cols();
  Eigen::VectorXd scale;
  const Eigen::MatrixXd As = unit_columns(A, scale);
  Eigen::VectorXd x = Eigen::VectorXd::Zero(n);
  std::vector<bool> passive(std::size_t(n), false);
  const double tol = 1e-12 * std::max(1.0, b.norm());
  for (int outer = 0; outer < 3 * n + 10; ++outer) {
    const Eigen::VectorXd w = As.transpose() * (b - As * x);
    long best = -1;
    for (long j = 0; j < n; ++j)
      if (!passive[std::size_t(j)] && scale(j) > 0.0 && w(j) > tol && (best < 0 || w(j) > w(best)))
        best = j;
    if (best < 0)
      break;
    passive[std::size_t(best)] = true;
    for (int inner = 0; inner < 3 * n + 10; ++inner) {
      std::vector<int> cols;
      for (long j = 0; j < n; ++j)
        if (passive[std::size_t(j)])
          cols.push_back(int(j));
      const Eigen::VectorXd z = solve_on(As, b, cols);
      bool feasible = true;
      double alpha = 1.0;
      for (int j : cols)
        if (z(j) <= 0.0) {
          feasible = false;
          alpha = std::min(alpha, x(j) / (x(j) - z(j)));
        }
      if (feasible) {
        x = z;
        break;
      }
      x += alpha * (z - x);
      for (int j : cols)
        if (x(j) <= 1e-15 * (1.0 + std::abs(z(j)))) {
          x(j) = 0.0;
          passive[std::size_t(j)] = false;
        }
    }
  }
  for (long j = 0; j < n; ++j)
    x(j) = scale(j) > 0.0 ? std::max(0.0, x(j)) / scale(j) : 0.0;
  return x;
}

ConstrainedSolution nnls_constrained(const Eigen::MatrixXd& A, const Eigen::VectorXd& b,
                                     const Eigen::MatrixXd& G) {
  // The NNLS solution when it already satisfies G x >= 0; otherwise a primal active-set method
  // for the convex quadratic program (Nocedal & Wright, Numerical Optimization, Alg. 16.3) from
  // the feasible vertex x = 0 with every bound in the working set W: solve the least squares
  // problem with W's constraints held as equalities, step to it or to the first constraint it
  // would violate (added to W); at the equality optimum, drop the constraint with the most
  // negative multiplier, or stop when none is. Lawson & Hanson's NNLS is its special case G = 0.
  ConstrainedSolution s;
  s.x = nnls(A, b);
  if (G.rows() == 0)
    return s;
  const Eigen::VectorXd g0 = G * s.x;
  bool satisfied = true;
  for (long i = 0; i < G.rows(); ++i)
    satisfied = satisfied && g0(i) >= -1e-12 * (G.row(i).cwiseAbs() * s.x.cwiseAbs()).sum();
  if (satisfied)
    return s;
  // Scaled variables y_j = |A_j| x_j (zero columns stay at 0); ||A x - b||^2 = ||R y - c||^2 +
  // const with A D^-1 = Q R (R need not be invertible: nothing is solved with it alone).
  const long n = A.cols(), g = G.rows(), rows = A.rows();
  Eigen::VectorXd scale;
  const Eigen::MatrixXd As = unit_columns(A, scale);
  Eigen::MatrixXd R = As, C = Eigen::MatrixXd::Zero(n + g, n);
  Eigen::VectorXd c = b;
  if (rows > n) {
    const Eigen::HouseholderQR<Eigen::MatrixXd> qr(As);
    R = qr.matrixQR().topRows(n).triangularView<Eigen::Upper>();
    c = (qr.householderQ().transpose() * b).head(n);
  }
  C.topRows(n).setIdentity();
  for (long j = 0; j < n; ++j)
    if (scale(j) > 0.0)
      C.block(n, j, g, 1) = G.col(j) / scale(j);
  std::vector<int> all(static_cast<std::size_t>(n));
  for (long j = 0; j < n; ++j)
    all[std::size_t(j)] = int(j);
  std::vector<int> W = all; // the bounds: y = 0 is their vertex
  std::vector<bool> in_W(std::size_t(n + g), false);
  for (int j : W)
    in_W[std::size_t(j)] = true;
  Eigen::VectorXd y = Eigen::VectorXd::Zero(n);
  const double tol = 1e-11 * std::max(1.0, (R.transpose() * c).norm());
  for (int it = 0; it < 20 * int(n + g) + 50; ++it) {
    const Eigen::MatrixXd Z = null_space_on(C, W, all);
    Eigen::VectorXd p = Eigen::VectorXd::Zero(n);
    if (Z.cols() > 0)
      p = Z * (R * Z).colPivHouseholderQr().solve(Eigen::VectorXd(c - R * y));
    if (p.norm() <= 1e-13 * (1.0 + y.norm())) {
      // Multipliers: R^T (R y - c) = C_W^T lambda.
      Eigen::MatrixXd CW(long(W.size()), n);
      for (std::size_t a = 0; a < W.size(); ++a)
        CW.row(long(a)) = C.row(W[a]);
      const Eigen::VectorXd grad = R.transpose() * (R * y - c);
      const Eigen::VectorXd lambda = CW.transpose().colPivHouseholderQr().solve(grad);
      long worst = -1;
      for (std::size_t a = 0; a < W.size(); ++a) {
        const bool fixed = W[a] < n && !(scale(W[a]) > 0.0); // a zero column stays at 0
        if (!fixed && lambda(long(a)) < -tol && (worst < 0 || lambda(long(a)) < lambda(worst)))
          worst = long(a);
      }
      if (worst < 0)
        break;
      in_W[std::size_t(W[std::size_t(worst)])] = false;
      W.erase(W.begin() + worst);
      continue;
    }
    double alpha = 1.0;
    int block = -1;
    const Eigen::VectorXd Cp = C * p, Cy = C * y;
    for (long i = 0; i < n + g; ++i)
      if (!in_W[std::size_t(i)] && Cp(i) < -1e-14 * (C.row(i).cwiseAbs() * p.cwiseAbs()).sum()) {
        const double t = std::max(0.0, -Cy(i) / Cp(i));
        if (t < alpha) {
          alpha = t;
          block = int(i);
        }
      }
    y += alpha * p;
    if (block >= 0) {
      W.push_back(block);
      in_W[std::size_t(block)] = true;
    }
  }
  for (long j = 0; j < n; ++j)
    s.x(j) = scale(j) > 0.0 ? std::max(0.0, y(j)) / scale(j) : 0.0;
  for (long i = 0; i < g; ++i)
    if (in_W[std::size_t(n + i)])
      s.active.push_back(int(i));
  return s;
}

CalibrationRun forward_run(const Parameters& p, double shear_rate,
                           const std::vector<double>& unloading) {
  p.validate();
  if (!unloading.empty() && unloading.size() != p.short_bins())
    throw std::invalid_argument("forward_run: one unloading rate per short bin");
  const std::vector<Mat6> G = unit_stiffness_of(p);
  const SteadyInputs in = inputs_of(p, shear_rate, &G);
  const SteadySpectrum s = spectrum_of(p, shear_rate, G);
  const SteadyBasis b = steady_basis(in);
  const std::size_t K = p.bins();
  CalibrationRun r;
  r.source = "forward model, gamma_dot = " + show(shear_rate);
  r.shear_rate = shear_rate;
  r.partition = p.partition;
  r.tail_start = p.partition.lower(p.short_bins());
  r.kt_ratio = p.tangential_ratio;
  r.n = s.n;
  r.S = s.S;
  r.hazard = in.rg;
  r.stress_rate = in.rg; // long bins: the population rate (not used by the fit)
  for (std::size_t k = 0; k < p.short_bins(); ++k) {
    const double u = unloading.empty() ? 0.0 : unloading[k];
    if (!(u >= 0.0 && u <= in.rs[k]))
      throw std::invalid_argument("forward_run: unloading rates in [0, stress rate]");
    r.stress_rate[k] = in.rs[k] - u;
  }
  const Eigen::VectorXd onset = b.onset * mandel::vec(p.onset_stress);
  for (std::size_t k = 0; k < K; ++k) {
    r.S_dashpot.push_back(mandel::mat(onset.segment<6>(6 * long(k))));
    r.fabric.push_back(
        rotate(p.fabric[k], cohort_rotation(p.objective_rate, shear_rate, s.mean_age[k])));
  }
  r.n_error.assign(K, 0.0);
  r.S_error.assign(K, Mat3::Zero());
  r.S_dashpot_error.assign(K, Mat3::Zero());
  r.hazard_error.assign(K, 0.0);
  r.stress_rate_error.assign(K, 0.0);
  r.breaks.assign(K, 0.0);
  r.exposure.assign(K, 0.0);
  r.formation = in.nu;
  r.formation_error = 0.0;
  return r;
}

/// sum_k g_k(gamma_dot_eq of the reference rate) basis_k: the stiffness scales' part of G*.
cd stiffness_modulus(const Parameters& p, const Eigen::VectorXcd& basis, double reference_rate) {
  const double gd = std::hypot(reference_rate, p.shear_rate_min);
  cd g = 0.0;
  for (std::size_t k = 0; k < p.bins(); ++k)
    g += p.stiffness_scale_at(k, gd) * basis(long(k));
  return g;
}

std::complex<double> complex_modulus(const Parameters& p, double reference_rate, double period) {
  p.validate();
  if (!(reference_rate > 0.0 && period > 0.0))
    throw std::invalid_argument("complex_modulus: reference rate and period > 0");
  const Eigen::VectorXcd basis = modulus_basis(p, unit_stiffness_of(p), reference_rate, period);
  cd g = stiffness_modulus(p, basis, reference_rate);
  if (p.viscosity > 0.0)
    g += p.viscosity * viscous_modulus_basis(p, unit_stiffness_of(p), reference_rate, period);
  return g;
}

OscillationRun forward_oscillation(const Parameters& p, double reference_rate, double period,
                                   double amplitude) {
  const cd g = complex_modulus(p, reference_rate, period);
  OscillationRun o;
  o.source = "forward model, T = " + show(period);
  o.period = period;
  o.amplitude = amplitude;
  o.reference_rate = reference_rate;
  o.storage = g.real();
  o.loss = g.imag();
  return o;
}

std::vector<std::pair<double, double>> lock_in_cycles(const std::vector<double>& time,
                                                      const std::vector<double>& sxz, double t0,
                                                      double period, double g0, int cycles) {
  const double w = 2.0 * 3.14159265358979323846 / period, gamma0 = g0 / w;
  std::vector<std::pair<double, double>> out;
  for (int c = 1; c < cycles; ++c) {
    const double a = c * period, b = (c + 1) * period, tm = 0.5 * (a + b);
    std::vector<std::array<double, 5>> rows;
    for (std::size_t i = 0; i < time.size() && i < sxz.size(); ++i) {
      const double t = time[i] - t0;
      if (t >= a - 1e-12 * period && t < b - 1e-9 * period)
        rows.push_back({1.0, (t - tm) / period, std::sin(w * t), std::cos(w * t), sxz[i]});
    }
    if (rows.size() < 8)
      continue;
    Eigen::MatrixXd A(long(rows.size()), 4);
    Eigen::VectorXd y(long(rows.size()));
    for (std::size_t i = 0; i < rows.size(); ++i) {
      for (int k = 0; k < 4; ++k)
        A(long(i), k) = rows[i][std::size_t(k)];
      y(long(i)) = rows[i][4];
    }
    const Eigen::VectorXd x = A.colPivHouseholderQr().solve(y);
    out.push_back({-x(3) / gamma0, x(2) / gamma0});
  }
  return out;
}

// ------------------------------------------------------------------------ reading

/// A run file opened for reading; one clear line when it is not an HDF5 file.
h5::File open_run_file(const std::string& path) {
  h5::quiet_errors();
  try {
    return h5::File::open_read(path);
  } catch (const h5::Error&) {
    throw InputError(path + ": cannot open it as an HDF5 run file");
  }
}

void require_run_data(const h5::File& file, const std::string& path,
                      std::initializer_list<const char*> datasets, const std::string& needs) {
  std::string missing;
  for (const char* d : datasets)
    if (!file.has(d))
      missing += (missing.empty() ? "/" : ", /") + std::string(d);
  if (!(file.has("constants") && file.open_group("constants").has_attr("schedule")))
    missing += (missing.empty() ? "" : ", ") + std::string("/constants@schedule");
  if (!missing.empty())
    throw InputError(path + ": missing " + missing + " (" + needs + ")");
}

OscillationRun read_oscillation_run(const std::string& path, double reference_rate) {
  h5::File file = open_run_file(path);
  require_run_data(file, path, {"stress/time", "stress/contact", "stress/kinetic"},
                   "enduring fit --oscillation needs the stress series of an `enduring dem` run "
                   "with an oscillate segment");
  const Schedule sched = Schedule::parse(file.open_group("constants").attr_string("schedule"));
  std::size_t seg = sched.segments().size();
  for (std::size_t i = 0; i < sched.segments().size(); ++i)
    if (sched.segments()[i].kind == SegmentKind::oscillate) {
      seg = i;
      break;
    }
  if (seg == sched.segments().size())
    throw InputError(path + ": /constants@schedule", sched.to_string(),
                     "a schedule with an oscillate segment (enduring fit --oscillation)");
  const Segment& s = sched.segments()[seg];
  if (std::abs(s.phase) > 0.0)
    throw InputError(path + ": oscillate phase", show(s.phase),
                     "0 (the lock-in assumes gamma_dot = A sin(2 pi t / T))");
  const int cycles = int(std::floor(s.cycles + 1e-9));
  const std::vector<StressSample> series = read_stress_series(file);
  std::vector<double> t, sxz;
  for (const auto& x : series) {
    t.push_back(x.time);
    const Mat3 m = x.total();
    sxz.push_back(0.5 * (m(0, 2) + m(2, 0)));
  }
  const auto cyc = lock_in_cycles(t, sxz, sched.start_of(seg), s.period, s.amplitude, cycles);
  if (cyc.size() < 2)
    throw InputError(path + ": /stress", std::to_string(t.size()) + " samples",
                     "at least 8 samples per cycle in 2 or more whole cycles after the first "
                     "(period " +
                         show(s.period) + ", " + std::to_string(cycles) + " cycles)");
  OscillationRun o;
  o.source = path;
  o.period = s.period;
  o.amplitude = s.amplitude;
  o.reference_rate = reference_rate > 0.0 ? reference_rate : std::abs(s.amplitude);
  o.cycles = int(cyc.size());
  auto mean_se = [&](bool loss, double& mean, double& se) {
    double sum = 0.0, sq = 0.0;
    for (const auto& c : cyc)
      sum += loss ? c.second : c.first;
    mean = sum / double(cyc.size());
    for (const auto& c : cyc)
      sq += std::pow((loss ? c.second : c.first) - mean, 2);
    se = std::sqrt(sq / double(cyc.size() - 1) / double(cyc.size()));
  };
  mean_se(false, o.storage, o.storage_error);
  mean_se(true, o.loss, o.loss_error);
  if (!(o.storage_error > 0.0 && o.loss_error > 0.0))
    throw InputError(path + ": lock-in",
                     "zero scatter over " + std::to_string(o.cycles) + " cycles",
                     "a measured run (the standard errors come from the cycle-to-cycle scatter)");
  return o;
}

CalibrationRun read_calibration_run(const std::string& path) {
  h5::File file = open_run_file(path);
  const std::string group = "age_statistics";
  if (!file.has(group))
    throw InputError(path + ": missing /age_statistics (the contact-age statistics of `enduring "
                            "dem` with Age statistics/Enabled = true)");
  const h5::Location g = file.open_group(group);
  const std::vector<std::string> with_error = {"spectrum/n",
                                               "spectrum/S",
                                               "spectrum/S_dashpot",
                                               "spectrum/breakage_rate",
                                               "spectrum/inverse_tau_S_pressure",
                                               "rates/formation"};
  std::vector<std::string> needed = {"age_partition/edges", "spectrum/breaks", "spectrum/exposure",
                                     "spectrum/fabric2", "spectrum/fabric4"};
  for (const auto& d : with_error) {
    needed.push_back(d);
    needed.push_back(d + "_error");
  }
  std::string missing;
  for (const auto& d : needed)
    if (!g.has(d))
      missing += (missing.empty() ? "" : ", ") + ("/" + group + "/" + d);
  for (const char* a : {"shear_rate", "particles", "volume", "tail_start"})
    if (!g.has_attr(a))
      missing += (missing.empty() ? "" : ", ") + ("/" + group + "@" + a);
  if (!missing.empty())
    throw InputError(path + ": missing " + missing +
                     " (needed by enduring fit; written by `enduring dem` with the age "
                     "statistics on and Blocks >= 2)");

  CalibrationRun r;
  r.source = path;
  r.partition = AgePartition::read(g, "age_partition");
  const std::size_t K = r.partition.size();
  auto read = [&](const std::string& name, std::size_t per_bin) {
    h5::Shape shape;
    std::vector<double> v = g.read<double>(name, &shape);
    if (v.size() != K * per_bin || shape.empty() || shape[0] != K)
      throw InputError(path + ": /" + group + "/" + name + " has " + std::to_string(v.size()) +
                       " values; expected " + std::to_string(K * per_bin) + " (" +
                       std::to_string(K) + " age bins)");
    return v;
  };
  auto tensors = [&](const std::string& name) {
    const std::vector<double> v = read(name, 9);
    std::vector<Mat3> out(K);
    for (std::size_t k = 0; k < K; ++k)
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
          out[k](i, j) = v[9 * k + 3 * std::size_t(i) + std::size_t(j)];
    return out;
  };
  r.shear_rate = g.attr_double("shear_rate");
  if (!(std::isfinite(r.shear_rate) && r.shear_rate > 0.0))
    throw InputError(path + ": /age_statistics@shear_rate", show(r.shear_rate),
                     "> 0: the calibration needs windows of steady shear");
  r.tail_start = g.attr_double("tail_start");
  r.volume = g.attr_double("volume");
  const double particles = double(g.attr_int("particles"));
  if (file.has("constants") && file.open_group("constants").has_attr("kt_ratio"))
    r.kt_ratio = file.open_group("constants").attr_double("kt_ratio");
  r.n = read("spectrum/n", 1);
  r.n_error = read("spectrum/n_error", 1);
  r.S = tensors("spectrum/S");
  r.S_error = tensors("spectrum/S_error");
  r.S_dashpot = tensors("spectrum/S_dashpot");
  r.S_dashpot_error = tensors("spectrum/S_dashpot_error");
  r.hazard = read("spectrum/breakage_rate", 1);
  r.hazard_error = read("spectrum/breakage_rate_error", 1);
  r.breaks = read("spectrum/breaks", 1);
  r.exposure = read("spectrum/exposure", 1);
  r.stress_rate = read("spectrum/inverse_tau_S_pressure", 1);
  r.stress_rate_error = read("spectrum/inverse_tau_S_pressure_error", 1);
  const std::vector<Mat3> f2 = tensors("spectrum/fabric2");
  const std::vector<double> f4 = read("spectrum/fabric4", 15);
  // fabric4 is stored as the components i <= j <= k <= l in lexicographic order (docs/hdf5.md).
  std::vector<std::array<int, 3>> stored;
  for (int i = 0; i < 3; ++i)
    for (int j = i; j < 3; ++j)
      for (int k = j; k < 3; ++k)
        for (int l = k; l < 3; ++l) {
          std::array<int, 3> count{0, 0, 0};
          ++count[std::size_t(i)], ++count[std::size_t(j)], ++count[std::size_t(k)],
              ++count[std::size_t(l)];
          stored.push_back(count);
        }
  for (std::size_t k = 0; k < K; ++k) {
    Fabric f;
    if (f2[k].allFinite() && std::abs(f2[k].trace() - 1.0) < 1e-6) {
      f.nn = sym(f2[k]);
      for (int m = 0; m < 15; ++m) {
        std::array<int, 3> want{0, 0, 0};
        for (int q = 0; q < 4; ++q)
          ++want[std::size_t(Fabric::nnnn_order[m][q] - 'x')];
        const auto at = std::find(stored.begin(), stored.end(), want) - stored.begin();
        f.nnnn[std::size_t(m)] = f4[15 * k + std::size_t(at)];
      }
    }
    r.fabric.push_back(f); // isotropic where the bin had no contacts
  }
  const double fr = g.read<double>("rates/formation")[0];
  const double fe = g.read<double>("rates/formation_error")[0];
  // rates/formation is per particle (2 F / (N T)); the law's is per volume, F / (V T).
  r.formation = fr * particles / (2.0 * r.volume);
  r.formation_error = fe * particles / (2.0 * r.volume);
  if (g.has("tail/c_s")) {
    const auto c = g.read<double>("tail/c_s");
    if (c.size() == 3) {
      r.c_s_tail = c[0];
      r.c_s_tail_lo = c[1];
      r.c_s_tail_hi = c[2];
    }
  }
  return r;
}

// ------------------------------------------------------------------ calibration

Parameters Calibration::parameters_of(const Eigen::VectorXd& th) const {
  Parameters p = parameters;
  const std::size_t ns = short_bins, K = p.bins();
  const std::size_t n1 = stage1_size(ns), lin = n1 + stage2_rates_size(ns), slope0 = 2 * ns + 3;
  p.population_rate_slope.clear();
  p.stress_rate_slope.clear();
  for (std::size_t k = 0; k < ns; ++k) {
    p.population_rate[k] = th(long(k));
    p.stress_rate[k] = th(long(ns + k)) + th(long(n1 + k)); // breaks + unloading
    if (short_rate_slopes) {
      p.population_rate_slope.push_back(th(long(slope0 + k)));
      // breaks + unloading (with the unloading per strain, breaks only)
      p.stress_rate_slope.push_back(th(long(slope0 + ns + k)) +
                                    (strain_unloading ? 0.0 : th(long(n1 + ns + 1 + k))));
    }
  }
  // Unloading per strain (3.3d): U_j of the short stiffness bins, the long ones the last's.
  p.unloading_per_strain.clear();
  for (std::size_t j = 0; j < K && strain_unloading; ++j)
    p.unloading_per_strain.push_back(th(long(n1 + ns + 1 + std::min(j, ns - 1))));
  p.c_s = 1.0 / th(long(2 * ns));
  p.c_S = fit_stress_weissenberg ? 1.0 / th(long(n1 + ns)) : 0.0;
  p.formation_rest = 0.0;
  p.formation_coefficient = std::exp(th(long(2 * ns + 1)));
  p.formation_exponent = th(long(2 * ns + 2));
  p.pressure_rate.assign(K, 0.0);
  for (std::size_t k = 0; k < K; ++k) {
    p.stiffness_scale[k] = th(long(lin + k));
    p.pressure_rate[k] = th(long(lin + K + k));
  }
  if (!fit_pressure)
    p.pressure_rate.clear();
  p.onset_stress.setZero();
  for (std::size_t r = 0; r < onset_rays.size(); ++r)
    p.onset_stress -= th(long(lin + 2 * K + r)) * onset_rays[r];
  p.viscosity = th(long(lin + 2 * K + onset_rays.size()));
  p.stiffness_scale_fast.clear();
  if (rate_dependent_stiffness) {
    for (std::size_t k = 0; k < K; ++k)
      p.stiffness_scale_fast.push_back(th(long(lin + 2 * K + onset_rays.size() + 1 + k)));
    p.stiffness_rate_slow = stiffness_rate_slow;
    p.stiffness_rate_fast = stiffness_rate_fast;
  }
  return p;
}

namespace {

/// The stage-2 problem: weighted rows of the spectrum data and their design at given rates.
struct SpectrumRows {
  struct Row {
    std::size_t run, bin;
    int comp;
    double value, sigma;
  };
  std::vector<Row> rows;
};

SpectrumRows spectrum_rows(const std::vector<CalibrationRun>& runs) {
  SpectrumRows s;
  for (std::size_t j = 0; j < runs.size(); ++j)
    for (std::size_t k = 0; k < runs[j].partition.size(); ++k)
      for (int c = 0; c < 6; ++c) {
        const int a = comp_i[c], b = comp_j[c];
        const Mat3 &S = runs[j].S[k], &E = runs[j].S_error[k];
        const double v = 0.5 * (S(a, b) + S(b, a)), e = 0.5 * (E(a, b) + E(b, a));
        if (usable(v, e))
          s.rows.push_back({j, k, c, v, e});
      }
  return s;
}

} // namespace

namespace {

/// A run's total sigma_xz and pressure of the spectrum (over the bins with finite values and
/// errors) and their variances, the bins' errors combined as independent (as in the fit).
struct RunTotals {
  double xz = 0.0, pressure = 0.0, xz_var = 0.0, pressure_var = 0.0;
};

RunTotals run_totals(const CalibrationRun& run) {
  RunTotals t;
  for (std::size_t k = 0; k < run.S.size() && k < run.S_error.size(); ++k) {
    const Mat3 &S = run.S[k], &E = run.S_error[k];
    if (!(S.allFinite() && E.allFinite()))
      continue;
    t.xz += 0.5 * (S(0, 2) + S(2, 0));
    t.pressure -= S.trace() / 3.0;
    t.xz_var += 0.25 * (E(0, 2) * E(0, 2) + E(2, 0) * E(2, 0));
    t.pressure_var += (E(0, 0) * E(0, 0) + E(1, 1) * E(1, 1) + E(2, 2) * E(2, 2)) / 9.0;
  }
  return t;
}

} // namespace

RunScatter replicate_scatter(const std::vector<CalibrationRun>& runs) {
  RunScatter r;
  std::vector<bool> used(runs.size(), false);
  double ss[2] = {0.0, 0.0}, jack[2] = {0.0, 0.0};
  std::size_t dof = 0;
  for (std::size_t i = 0; i < runs.size(); ++i) {
    if (used[i])
      continue;
    std::vector<std::size_t> group;
    for (std::size_t j = i; j < runs.size(); ++j)
      if (!used[j] &&
          std::abs(runs[j].shear_rate - runs[i].shear_rate) <= 1e-9 * runs[i].shear_rate) {
        group.push_back(j);
        used[j] = true;
      }
    if (group.size() < 2)
      continue;
    // Per run: total sigma_xz and pressure of the spectrum, their variances (bins independent)
    std::vector<std::array<double, 2>> x, var;
    for (std::size_t j : group) {
      const RunTotals t = run_totals(runs[j]);
      x.push_back({t.xz, t.pressure});
      var.push_back({t.xz_var, t.pressure_var});
    }
    for (int q = 0; q < 2; ++q) {
      double mean = 0.0;
      for (const auto& v : x)
        mean += v[std::size_t(q)] / double(x.size());
      for (std::size_t a = 0; a < x.size(); ++a) {
        ss[q] += std::pow((x[a][std::size_t(q)] - mean) / mean, 2);
        jack[q] += var[a][std::size_t(q)] / (mean * mean);
      }
    }
    dof += group.size() - 1;
    r.runs += group.size();
    ++r.groups;
  }
  if (r.groups == 0)
    return r;
  const double n = double(r.runs);
  const double s2x = std::max(0.0, ss[0] / double(dof) - jack[0] / n),
               s2p = std::max(0.0, ss[1] / double(dof) - jack[1] / n);
  r.shear = std::sqrt(s2x);
  r.pressure = std::sqrt(s2p);
  r.value = std::sqrt(0.5 * (s2x + s2p));
  r.jackknife = std::sqrt(jack[0] / n);
  return r;
}

Calibration calibrate(const std::vector<CalibrationRun>& runs, const CalibrationOptions& o) {
  if (runs.empty())
    throw InputError("enduring fit: no run files given");
  const AgePartition& part = runs[0].partition;
  const std::size_t K = part.size();
  for (const CalibrationRun& r : runs) {
    if (!(r.partition == part))
      throw InputError(r.source + ": age partition", r.partition.to_string(),
                       "the same partition in every run file (" + runs[0].source + " has " +
                           part.to_string() + ")");
    if (!(std::isfinite(r.shear_rate) && r.shear_rate > 0.0))
      throw InputError(r.source + ": shear rate", show(r.shear_rate), "> 0 (steady shear)");
    const bool sizes = r.n.size() == K && r.n_error.size() == K && r.S.size() == K &&
                       r.S_error.size() == K && r.hazard.size() == K &&
                       r.hazard_error.size() == K && r.stress_rate.size() == K &&
                       r.stress_rate_error.size() == K && r.fabric.size() == K &&
                       r.breaks.size() == K && r.exposure.size() == K;
    if (!sizes)
      throw InputError(r.source + ": per-bin data", "sizes",
                       "one value per bin of the partition (" + std::to_string(K) + ")");
  }
  const double long_age = std::isnan(o.long_age) ? runs[0].tail_start : o.long_age;
  std::size_t long_bins = 0;
  for (std::size_t k = 0; k < K; ++k)
    if (part.lower(k) >= long_age * (1.0 - 1e-12))
      ++long_bins;
  if (!(long_bins >= 1 && long_bins + 1 <= K))
    throw InputError("--long-age", show(long_age),
                     "an age at or below the partition's last edge and above 0 (at least one "
                     "short and one long bin): " +
                         part.to_string());
  // theta = [stage 1: n1 | unloading rates u_k, 1/c_S, their slopes u1_k: nq | g_k, q_k, t_r,
  // eta, and with a rate-dependent stiffness g_k at the fast node: nlin].
  const std::size_t ns = K - long_bins, n1 = Calibration::stage1_size(ns), nray = 5,
                    nq = Calibration::stage2_rates_size(ns);
  const std::size_t J = runs.size();
  std::vector<double> gd(J);
  for (std::size_t j = 0; j < J; ++j)
    gd[j] =
        std::sqrt(runs[j].shear_rate * runs[j].shear_rate + o.shear_rate_min * o.shear_rate_min);
  const auto [gd_lo, gd_hi] = std::minmax_element(gd.begin(), gd.end());
  // Stiffness scales at the slowest and the fastest run, linear in ln gamma_dot_eq between
  // them (docs/theory.md 3.3b), when the runs span more than one rate.
  const bool rate_stiffness = o.rate_dependent_stiffness && *gd_hi > *gd_lo * (1.0 + 1e-6);
  const std::size_t nfast = rate_stiffness ? K : 0;
  const std::size_t lin = n1 + nq, nlin = 2 * K + nray + 1 + nfast, n = lin + nlin, n2 = nq + nlin;
  const long visc_col = long(2 * K + nray); // the contact viscosity's column (3.3a)
  const long fast_col = visc_col + 1;       // the fast node's stiffness scales (3.3b)
  const double z = normal_quantile(0.5 + 0.5 * o.confidence);

  Calibration c;
  c.short_bins = ns;
  c.fit_unloading = o.fit_unloading;
  c.fit_stress_weissenberg = o.fit_stress_weissenberg;
  c.fit_pressure = o.fit_pressure;
  c.c_p_source = o.c_p_source;
  c.monotone_flow_curve = o.monotone_flow_curve;
  c.flow_curve_min_slope = o.flow_curve_min_slope;
  c.onset_rays = onset_rays();
  c.confidence = o.confidence;
  for (const auto& r : runs) {
    c.shear_rates.push_back(r.shear_rate);
    c.sources.push_back(r.source);
  }
  for (std::size_t k = 0; k < ns; ++k)
    c.names.push_back("population rate " + std::to_string(k));
  for (std::size_t k = 0; k < ns; ++k)
    c.names.push_back("stress rate through breaks " + std::to_string(k));
  c.names.push_back("1/c_s");
  c.names.push_back("ln nu_1");
  c.names.push_back("beta");
  for (std::size_t k = 0; k < ns; ++k)
    c.names.push_back("population rate slope " + std::to_string(k));
  for (std::size_t k = 0; k < ns; ++k)
    c.names.push_back("stress rate through breaks slope " + std::to_string(k));
  for (std::size_t k = 0; k < ns; ++k)
    c.names.push_back("unloading rate " + std::to_string(k));
  c.names.push_back("1/c_S");
  for (std::size_t k = 0; k < ns; ++k)
    c.names.push_back((o.strain_unloading ? "unloading per strain " : "unloading rate slope ") +
                      std::to_string(k));
  for (std::size_t k = 0; k < K; ++k)
    c.names.push_back("stiffness scale " + std::to_string(k));
  for (std::size_t k = 0; k < K; ++k)
    c.names.push_back("collisional pressure rate " + std::to_string(k));
  for (std::size_t r = 0; r < nray; ++r)
    c.names.push_back("onset ray " + std::to_string(r));
  c.names.push_back("contact viscosity");
  for (std::size_t k = 0; k < nfast; ++k)
    c.names.push_back("stiffness scale fast " + std::to_string(k));
  c.rate_dependent_stiffness = rate_stiffness;
  if (rate_stiffness) {
    c.stiffness_rate_slow = *gd_lo;
    c.stiffness_rate_fast = *gd_hi;
  }
  Eigen::VectorXd theta = Eigen::VectorXd::Zero(long(n));
  Eigen::MatrixXd C1 = Eigen::MatrixXd::Zero(long(n1), long(n1));
  c.at_bound.assign(n, false);

  // ---- stage 1a: short-age breakage and stress-loss rates per bin, r = r0 + r1 gamma_dot_eq
  // (weighted LS over the runs, r0 >= 0; one distinct rate, or slopes off: the weighted mean)
  const bool slopes = o.short_rate_slopes && *gd_hi - *gd_lo > 1e-9 * *gd_hi;
  c.short_rate_slopes = slopes;
  if (o.strain_unloading && o.stiffness_strain_rate == 0.0)
    throw InputError("--unloading-age", "strain",
                     "with --stiffness-age strain or RATE (U_j is per stiffness bin, 3.3d)");
  if (o.strain_unloading && !o.fit_unloading)
    throw InputError("--unloading-age", "strain", "with --unloading fit (U_j is fitted)");
  c.strain_unloading = o.strain_unloading;
  auto fit_rates = [&](bool stress, std::size_t offset, std::size_t slope_offset, Residual& res) {
    double chi2 = 0.0;
    long dof = 0;
    std::vector<long> block; // the rows/columns of C1 this quantity fills
    for (std::size_t k = 0; k < ns; ++k) {
      std::vector<std::array<double, 3>> pts; // value, sigma, gamma_dot_eq
      for (std::size_t j = 0; j < J; ++j) {
        const CalibrationRun& r = runs[j];
        double v = stress ? r.stress_rate[k] : r.hazard[k];
        double s = stress ? r.stress_rate_error[k] : hazard_sigma(r, k);
        if (stress && std::isfinite(v) && !(std::isfinite(s) && s > 0.0)) {
          // No error of its own: the relative error of the breakage rate (same breaks).
          const double sh = hazard_sigma(r, k);
          s = r.hazard[k] > 0.0 && v > 0.0 ? v * sh / r.hazard[k] : sh;
        }
        if (!usable(v, s))
          continue;
        pts.push_back({v, s, gd[j]});
      }
      const long i = long(offset + k), is = long(slope_offset + k);
      if (pts.empty()) {
        if (stress && o.fit_unloading) {
          c.notes.push_back("bin " + std::to_string(k) +
                            ": no stress loss through breaks measured; 0 (the unloading rate "
                            "carries the stress loss)");
          c.at_bound[std::size_t(i)] = true;
        } else if (stress) {
          // The population rate's values and covariance (identical parameters).
          const std::array<long, 2> to{i, is}, from{long(k), long(2 * ns + 3 + k)};
          for (std::size_t a = 0; a < 2; ++a) {
            theta(to[a]) = theta(from[a]);
            for (std::size_t b = 0; b < 2; ++b) {
              C1(to[a], to[b]) = C1(from[a], from[b]);
              C1(to[a], from[b]) = C1(from[b], to[a]) = C1(from[a], from[b]);
            }
          }
          c.notes.push_back("bin " + std::to_string(k) +
                            ": no stress-loss rate measured; 1/tau_S = 1/tau_g");
        } else {
          c.notes.push_back("bin " + std::to_string(k) + ": no breakage data; rate 0");
          c.at_bound[std::size_t(i)] = true;
        }
        continue;
      }
      double sw = 0.0, swg = 0.0, swgg = 0.0, swv = 0.0, swgv = 0.0, glo = pts[0][2], ghi = glo;
      for (const auto& [v, s, g] : pts) {
        const double w = 1.0 / (s * s);
        sw += w;
        swg += w * g;
        swgg += w * g * g;
        swv += w * v;
        swgv += w * g * v;
        glo = std::min(glo, g);
        ghi = std::max(ghi, g);
      }
      double r0 = swv / sw, r1 = 0.0;
      block.push_back(i);
      if (slopes && ghi - glo > 1e-9 * ghi) {
        const double det = sw * swgg - swg * swg;
        r0 = (swgg * swv - swg * swgv) / det;
        r1 = (sw * swgv - swg * swv) / det;
        if (r0 > 0.0) {
          C1(i, i) = swgg / det;
          C1(is, is) = sw / det;
          C1(i, is) = C1(is, i) = -swg / det;
          res.parameters += 2;
        } else { // r0 = 0 at its bound: r = r1 gamma_dot_eq
          r0 = 0.0;
          r1 = swgv / swgg;
          C1(is, is) = 1.0 / swgg;
          c.at_bound[std::size_t(i)] = true;
          res.parameters += 1;
        }
        block.push_back(is);
      } else {
        C1(i, i) = 1.0 / sw;
        c.at_bound[std::size_t(i)] = r0 <= 0.0;
        r0 = std::max(0.0, r0);
        res.parameters += 1;
      }
      theta(i) = r0;
      theta(is) = r1;
      for (const auto& [v, s, g] : pts)
        chi2 += std::pow((v - r0 - r1 * g) / s, 2);
      res.points += pts.size();
    }
    res.chi2 = chi2;
    dof = long(res.points) - long(res.parameters);
    const double birge = dof > 0 ? std::max(1.0, chi2 / double(dof)) : 1.0;
    for (const long a : block)
      for (const long b : block)
        C1(a, b) *= birge;
  };
  const std::string law_form = slopes ? "r0 + r1 gamma_dot_eq" : "rate-independent";
  Residual res_g{"short-age breakage rates 1/tau_g,k (" + law_form + ")"};
  Residual res_s{"short-age stress loss through breaks b_k (pressure-weighted, " + law_form + ")"};
  const std::size_t slope0 = 2 * ns + 3; // the slopes' block of stage 1
  fit_rates(false, 0, slope0, res_g);
  if (o.stress_rate_from_population) {
    for (const std::size_t from : {std::size_t(0), slope0})
      for (const std::size_t to : {std::size_t(0), slope0}) {
        const long f = long(from), t = long(to), d = long(ns);
        C1.block(f + d, t + d, d, d) = C1.block(f, t, d, d);
        C1.block(f + d, t, d, d) = C1.block(f, t, d, d);
        C1.block(f, t + d, d, d) = C1.block(f, t, d, d);
      }
    for (std::size_t k = 0; k < ns; ++k) {
      theta(long(ns + k)) = theta(long(k));
      theta(long(slope0 + ns + k)) = theta(long(slope0 + k));
      c.at_bound[ns + k] = c.at_bound[k];
    }
    res_s.quantity += " [not fitted: = 1/tau_g]";
    res_s.fitted = false;
    c.notes.push_back("short-age stress-loss rates set to the breakage rates (Eq. 13)");
  } else {
    fit_rates(true, ns, slope0 + ns, res_s);
  }
  if (o.short_rate_slopes && !slopes)
    c.notes.push_back("one shear rate: short-age rates rate-independent (no slopes fitted)");

  // ---- stage 1b: Eq. 23 across bins and runs, 1/tau = x gamma_dot_eq with x = 1/c_s
  {
    double swg = 0.0, swgh = 0.0;
    std::vector<std::array<double, 3>> pts;
    for (std::size_t j = 0; j < J; ++j)
      for (std::size_t k = ns; k < K; ++k) {
        const double v = runs[j].hazard[k], s = hazard_sigma(runs[j], k);
        if (!usable(v, s))
          continue;
        pts.push_back({v, s, gd[j]});
        swg += gd[j] * gd[j] / (s * s);
        swgh += gd[j] * v / (s * s);
      }
    const double x = swg > 0.0 ? swgh / swg : 0.0;
    if (!(x > 0.0)) {
      std::string files;
      for (const auto& r : runs)
        files += (files.empty() ? "" : ", ") + r.source;
      throw InputError(files + ": no breaks of contacts older than " + show(long_age) +
                       ": c_s (Eq. 23) cannot be fitted (a longer window, or a lower --long-age)");
    }
    Residual res{"long-age breakage rates, 1/tau = gamma_dot_eq/c_s (Eq. 23)"};
    for (const auto& [v, s, g] : pts)
      res.chi2 += (v - x * g) * (v - x * g) / (s * s);
    res.points = pts.size();
    res.parameters = 1;
    const long dof = long(pts.size()) - 1;
    theta(long(2 * ns)) = x;
    C1(long(2 * ns), long(2 * ns)) =
        (1.0 / swg) * (dof > 0 ? std::max(1.0, res.chi2 / double(dof)) : 1.0);
    c.residuals.push_back(res_g);
    c.residuals.push_back(res);
    c.residuals.push_back(res_s);
  }

  // ---- stage 1c: formation rate nu = nu_1 gamma_dot_eq^beta, log-linear
  {
    std::vector<std::array<double, 3>> pts; // ln nu, sigma of ln nu, ln gd
    for (std::size_t j = 0; j < J; ++j) {
      const double v = runs[j].formation, s = runs[j].formation_error;
      if (usable(v, s) && v > 0.0)
        pts.push_back({std::log(v), s / v, std::log(gd[j])});
    }
    if (pts.empty())
      throw InputError(runs[0].source + ": /age_statistics/rates/formation", "no usable value",
                       "a formation rate > 0 with a standard error (Blocks >= 2)");
    double lo = pts[0][2], hi = pts[0][2];
    for (const auto& p : pts) {
      lo = std::min(lo, p[2]);
      hi = std::max(hi, p[2]);
    }
    const long i0 = long(2 * ns + 1), i1 = i0 + 1;
    Residual res{"formation rate nu = nu_1 gamma_dot_eq^beta"};
    res.points = pts.size();
    if (hi - lo > 1e-6) {
      Eigen::Matrix2d N = Eigen::Matrix2d::Zero();
      Eigen::Vector2d rhs = Eigen::Vector2d::Zero();
      for (const auto& [y, s, x] : pts) {
        const Eigen::Vector2d a(1.0, x);
        N += a * a.transpose() / (s * s);
        rhs += a * y / (s * s);
      }
      const Eigen::Vector2d sol = N.ldlt().solve(rhs);
      for (const auto& [y, s, x] : pts)
        res.chi2 += std::pow((y - sol(0) - sol(1) * x) / s, 2);
      res.parameters = 2;
      const long dof = long(pts.size()) - 2;
      const Eigen::Matrix2d cov =
          N.inverse() * (dof > 0 ? std::max(1.0, res.chi2 / double(dof)) : 1.0);
      theta(i0) = sol(0);
      theta(i1) = sol(1);
      C1.block(i0, i0, 2, 2) = cov;
      if (!(sol(1) > 0.0))
        throw InputError("formation rate", "exponent " + show(sol(1)),
                         "a formation rate that grows with the shear rate (beta > 0)");
    } else {
      double sw = 0.0, swy = 0.0;
      for (const auto& [y, s, x] : pts) {
        sw += 1.0 / (s * s);
        swy += (y - x) / (s * s);
      }
      theta(i0) = swy / sw;
      theta(i1) = 1.0;
      for (const auto& [y, s, x] : pts)
        res.chi2 += std::pow((y - x - theta(i0)) / s, 2);
      res.parameters = 1;
      const long dof = long(pts.size()) - 1;
      C1(i0, i0) = (1.0 / sw) * (dof > 0 ? std::max(1.0, res.chi2 / double(dof)) : 1.0);
      c.notes.push_back("one shear rate: formation exponent beta = 1 (not fitted)");
    }
    c.residuals.push_back(res);
  }

  // ---- the start of stage 2: stress leaves a short bin with its population (u_k = r_g,k - b_k,
  // Eq. 13's single rate where the breaks do not carry it) and c_S = c_s
  for (std::size_t k = 0; k < ns; ++k)
    theta(long(n1 + k)) =
        o.fit_unloading ? std::max(theta(long(k)) - theta(long(ns + k)), 1e-3 * theta(long(k)))
                        : 0.0;
  theta(long(n1 + ns)) = theta(long(2 * ns));
  // The slopes u1_k (or the unloading per strain U_j, 3.3d, which at the stiffness-age reference
  // rate is u1_j again): the part of r1_g the breaks' b1 do not carry.
  for (std::size_t k = 0; k < ns && c.short_rate_slopes && o.fit_unloading; ++k)
    theta(long(n1 + ns + 1 + k)) =
        std::max(0.0, theta(long(2 * ns + 3 + k)) - theta(long(3 * ns + 3 + k))); // r1_g - b1
  if (o.strain_unloading) {
    // The unloading per strain U_j equals the slope u1_j of the time law at the stiffness-age
    // reference rate (3.3d): start from that law's converged rates, U_j = its u1_j. From Eq. 13's
    // start the first steps run far out (U_j ~ 1e3), where the projected residual is flat.
    CalibrationOptions simpler = o;
    simpler.strain_unloading = false;
    const Calibration c0 = calibrate(runs, simpler);
    theta.segment(long(n1), long(nq)) = c0.theta.segment(long(n1), long(nq));
  }
  if (rate_stiffness) {
    // The rate-dependent stiffness nests the rate-independent one (g_fast = g_slow): start from
    // the latter's converged rates, so that the variable projection cannot end in a worse
    // minimum than the simpler law's (from Eq. 13's start it can: the residual has several).
    CalibrationOptions simpler = o;
    simpler.rate_dependent_stiffness = false;
    const Calibration c0 = calibrate(runs, simpler);
    theta.segment(long(n1), long(nq)) = c0.theta.segment(long(n1), long(nq));
  }

  // ---- the law's structure: partition, rates, fabric (counter-rotated to the birth frame)
  Parameters& p = c.parameters;
  p = Parameters{};
  p.partition = part;
  p.long_bins = long_bins;
  p.population_rate.assign(ns, 0.0);
  p.stress_rate.assign(ns, 0.0);
  p.stiffness = o.stiffness;
  p.stiffness_scale.assign(K, 1.0);
  p.objective_rate = o.objective_rate;
  p.shear_rate_min = o.shear_rate_min;
  // Strain-age stiffness (docs/theory.md 3.3c): the stiffness bins in strain, gamma_r times the
  // age edges; by default gamma_r is the geometric mean of the runs' gamma_dot_eq, so the bins
  // are as far from the slowest run's ages as from the fastest's.
  if (o.stiffness_strain_rate != 0.0) {
    if (o.rate_dependent_stiffness)
      throw InputError("--stiffness-age", "strain",
                       "a strain-age stiffness or --stiffness-rates interpolated, not both");
    double log_sum = 0.0;
    for (double g : gd)
      log_sum += std::log(g);
    p.stiffness_strain_rate =
        o.stiffness_strain_rate > 0.0 ? o.stiffness_strain_rate : std::exp(log_sum / double(J));
  }
  // Below the slowest run the fitted power law is not extrapolated: a constant formation per
  // unit strain (docs/theory.md 3.4). Every calibrated rate has gamma_dot_eq >= it, so the fit
  // itself does not see it.
  if (o.quasistatic_formation)
    p.formation_quasistatic_rate = *std::min_element(c.shear_rates.begin(), c.shear_rates.end());
  // On request, a short rate that falls over the calibrated rates is not extrapolated beyond
  // the fastest run (docs/theory.md 3.2; biased where the fall is noise, so not the default).
  if (slopes && o.slope_limit_at_fastest)
    p.slope_limit_rate = *std::max_element(c.shear_rates.begin(), c.shear_rates.end());
  p.c_p = o.c_p;
  p.c_f = o.c_f;
  p.tension_clamp = true;
  if (std::isfinite(o.tangential_ratio)) {
    p.tangential_ratio = o.tangential_ratio;
  } else {
    bool all = true;
    for (const auto& r : runs)
      all = all && std::isfinite(r.kt_ratio) && std::abs(r.kt_ratio - runs[0].kt_ratio) <= 1e-9;
    p.tangential_ratio = all ? runs[0].kt_ratio : 0.0;
    if (!all && o.stiffness == StiffnessModel::fabric)
      c.notes.push_back("no common /constants@kt_ratio: tangential stiffness ratio 0");
  }
  p.fabric.assign(K, Fabric{});
  c.theta = theta;
  {
    Parameters q = c.parameters_of(theta);
    std::vector<double> wsum(K, 0.0);
    std::vector<Fabric> mean(K);
    for (auto& f : mean) {
      f.nn.setZero();
      f.nnnn.fill(0.0);
    }
    for (std::size_t j = 0; j < J; ++j) {
      const SteadyBasis b = steady_basis(inputs_of(q, runs[j].shear_rate, nullptr));
      for (std::size_t k = 0; k < K; ++k) {
        const double w = runs[j].n[k] * runs[j].volume;
        if (!(w > 0.0) || !std::isfinite(w))
          continue;
        const Fabric f = rotate(
            runs[j].fabric[k],
            cohort_rotation(o.objective_rate, runs[j].shear_rate, b.mean_age[k]).transpose());
        mean[k].nn += w * f.nn;
        for (int m = 0; m < 15; ++m)
          mean[k].nnnn[std::size_t(m)] += w * f.nnnn[std::size_t(m)];
        wsum[k] += w;
      }
    }
    for (std::size_t k = 0; k < K; ++k)
      if (wsum[k] > 0.0) {
        p.fabric[k].nn = mean[k].nn / wsum[k];
        for (int m = 0; m < 15; ++m)
          p.fabric[k].nnnn[std::size_t(m)] = mean[k].nnnn[std::size_t(m)] / wsum[k];
      }
  }
  {
    Parameters unit = c.parameters_of(theta);
    unit.stiffness_scale.assign(K, 1.0);
    unit.onset_stress.setZero();
    for (std::size_t k = 0; k < ns; ++k) { // the law's validation needs rates >= 0
      unit.population_rate[k] = std::max(0.0, unit.population_rate[k]);
      unit.stress_rate[k] = std::max(0.0, unit.stress_rate[k]);
    }
    c.unit_stiffness = unit_stiffness_of(unit);
  }

  // ---- stage 2: the spectrum, NNLS in (g_k, onset rays)
  const SpectrumRows data = spectrum_rows(runs);
  // The run-to-run scatter (10.9): a relative error s common to all of one run's spectrum.
  c.replicates = replicate_scatter(runs);
  c.run_scatter = o.run_scatter < 0.0 ? c.replicates.value : o.run_scatter;
  struct RunWhitening {
    long start = 0, rows = 0;
    Eigen::VectorXd unit; // u / |u|
    double alpha = 0.0;   // 1/sqrt(1 + s^2 |u|^2) - 1
  };
  std::vector<RunWhitening> whitening;
  // u is the model's, not the data's: with the data's the fit shrinks the whole law (halved on
  // the paper tier's runs: a run's level is nearly free, and a smaller model has a smaller
  // absolute misfit; D'Agostini's bias). The model is the fit without the scatter ("t0").
  std::vector<SteadySpectrum> t0_model;
  if (c.run_scatter > 0.0) {
    CalibrationOptions plain = o;
    plain.run_scatter = 0.0;
    const Calibration t0 = calibrate(runs, plain);
    for (const CalibrationRun& r : runs)
      t0_model.push_back(spectrum_of(t0.parameters, r.shear_rate, t0.unit_stiffness));
  }
  for (std::size_t i = 0; i < data.rows.size() && c.run_scatter > 0.0;) {
    RunWhitening w;
    w.start = long(i);
    const std::size_t run = data.rows[i].run;
    while (i < data.rows.size() && data.rows[i].run == run)
      ++i;
    w.rows = long(i) - w.start;
    w.unit.resize(w.rows);
    for (long r = 0; r < w.rows; ++r) {
      const auto& row = data.rows[std::size_t(w.start + r)];
      const Mat3& S = t0_model[run].S[row.bin];
      const int a = comp_i[row.comp], b = comp_j[row.comp];
      w.unit(r) = 0.5 * (S(a, b) + S(b, a)) / row.sigma;
    }
    const double norm = w.unit.norm();
    if (norm > 0.0) {
      w.unit /= norm;
      w.alpha = 1.0 / std::sqrt(1.0 + c.run_scatter * c.run_scatter * norm * norm) - 1.0;
    }
    whitening.push_back(std::move(w));
  }
  if (data.rows.size() < nlin)
    throw InputError(runs[0].source + ": /age_statistics/spectrum/S",
                     std::to_string(data.rows.size()) + " usable components",
                     "at least " + std::to_string(nlin) +
                         " components with standard errors > 0 over all runs");
  Eigen::MatrixXd ray_vecs(6, long(nray));
  for (std::size_t r = 0; r < nray; ++r)
    ray_vecs.col(long(r)) = -mandel::vec(c.onset_rays[r]);
  // Rows: the spectrum's components, then G' and G'' of each oscillation (docs/theory.md 10.6:
  // linear in the stiffness scales, nothing from q_k or the onset stress).
  const std::size_t no = o.oscillations.size();
  for (const OscillationRun& x : o.oscillations)
    if (!(x.period > 0.0 && x.reference_rate > 0.0 && x.storage_error > 0.0 && x.loss_error > 0.0 &&
          std::isfinite(x.storage) && std::isfinite(x.loss)))
      throw InputError(x.source + ": oscillation datum",
                       "T = " + show(x.period) + ", G' = " + show(x.storage) + " +- " +
                           show(x.storage_error) + ", G'' = " + show(x.loss) + " +- " +
                           show(x.loss_error),
                       "a period > 0, a reference rate > 0 and finite moduli with errors > 0");
  // G'' is fitted only on request (o.fit_loss_modulus): the law's cohorts are Maxwell elements,
  // so its viscosity at high frequency can only come from bins with u_k >> omega, while the
  // DEM's G'' ~ 1.6 omega there is the contact dashpots of every age (docs/theory.md 10.6).
  const long per = o.fit_loss_modulus ? 2 : 1;
  const long ms = long(data.rows.size()), m2 = ms + per * long(no);
  std::vector<SteadyCache> caches; // per run: the bin integrals of the last rates
  // The flow curve held non-decreasing (docs/theory.md 10.7): sigma_xz at the report's flow-curve
  // rates is linear in the stage-2 linear parameters, so each consecutive pair is one linear
  // inequality, sigma(r_{i+1}) - (r_{i+1}/r_i)^s sigma(r_i) >= 0.
  const double fastest_run = *std::max_element(c.shear_rates.begin(), c.shear_rates.end());
  const std::vector<double> flow_rates =
      log_rates(std::max(o.flow_curve_from, o.shear_rate_min), o.flow_curve_factor * fastest_run,
                o.flow_curve_per_decade);
  const long nflow = o.monotone_flow_curve ? long(flow_rates.size()) : 0;
  std::vector<SteadyCache> flow_caches; // per flow-curve rate
  const int xz = 4;                     // the Mandel component sqrt2 S_xz
  auto design = [&](const Eigen::VectorXd& th, Eigen::MatrixXd& A, Eigen::VectorXd& b,
                    Eigen::MatrixXd* Gf = nullptr) {
    const Parameters q = c.parameters_of(th);
    A.resize(m2, long(nlin));
    b.resize(m2);
    // The stiffness columns at a rate: (1 - w) for the slow node's scales, w for the fast one's.
    auto stiffness_into = [&](Eigen::MatrixXd& M, long row, double rate,
                              const Eigen::RowVectorXd& basis) {
      const double w = q.stiffness_weight(std::hypot(rate, q.shear_rate_min));
      M.block(row, 0, 1, long(K)) = (1.0 - w) * basis;
      if (nfast > 0)
        M.block(row, fast_col, 1, long(K)) = w * basis;
    };
    auto stiffness_block = [&](long row, double rate, const Eigen::RowVectorXd& basis) {
      stiffness_into(A, row, rate, basis);
    };
    if (Gf) {
      // Rows: sigma_xz (the sum over bins) at each flow-curve rate; then the differences.
      Eigen::MatrixXd F = Eigen::MatrixXd::Zero(nflow, long(nlin));
      for (long f = 0; f < nflow; ++f) {
        const SteadyInputs in = inputs_of(q, flow_rates[std::size_t(f)], &c.unit_stiffness);
        if (flow_caches.size() < std::size_t(nflow))
          flow_caches.emplace_back(in);
        const SteadyBasis B = flow_caches[std::size_t(f)].basis(in);
        const double fac = mandel_factor(xz);
        Eigen::RowVectorXd scale = Eigen::RowVectorXd::Zero(long(K));
        for (std::size_t k = 0; k < K; ++k) {
          const long mr = 6 * long(k) + xz;
          scale += fac * B.scale.row(mr);
          if (o.fit_pressure)
            F.block(f, long(K), 1, long(K)) += fac * B.pressure.row(mr);
          F.block(f, long(2 * K), 1, long(nray)) += fac * B.onset.row(mr) * ray_vecs;
          if (o.fit_viscosity)
            F(f, visc_col) += fac * B.viscous(mr);
        }
        stiffness_into(F, f, flow_rates[std::size_t(f)], scale);
      }
      Gf->resize(std::max(0L, nflow - 1), long(nlin));
      for (long f = 0; f + 1 < nflow; ++f)
        Gf->row(f) =
            F.row(f + 1) - std::pow(flow_rates[std::size_t(f + 1)] / flow_rates[std::size_t(f)],
                                    o.flow_curve_min_slope) *
                               F.row(f);
    }
    for (std::size_t j = 0; j < no; ++j) {
      const OscillationRun& x = o.oscillations[j];
      const Eigen::VectorXcd g = modulus_basis(q, c.unit_stiffness, x.reference_rate, x.period);
      const long r = ms + per * long(j);
      A.row(r).setZero();
      stiffness_block(r, x.reference_rate, g.real().transpose() / x.storage_error);
      b(r) = x.storage / x.storage_error;
      if (per == 2) {
        A.row(r + 1).setZero();
        stiffness_block(r + 1, x.reference_rate, g.imag().transpose() / x.loss_error);
        if (o.fit_viscosity) // the dashpots add i w eta_eff: to G'' only
          A(r + 1, visc_col) =
              viscous_modulus_basis(q, c.unit_stiffness, x.reference_rate, x.period).imag() /
              x.loss_error;
        b(r + 1) = x.loss / x.loss_error;
      }
    }
    std::vector<SteadyBasis> bases;
    for (std::size_t j = 0; j < J; ++j) {
      const SteadyInputs in = inputs_of(q, runs[j].shear_rate, &c.unit_stiffness);
      if (caches.size() < J)
        caches.emplace_back(in);
      bases.push_back(caches[j].basis(in));
    }
    for (long i = 0; i < ms; ++i) {
      const auto& row = data.rows[std::size_t(i)];
      const SteadyBasis& B = bases[row.run];
      const long mr = 6 * long(row.bin) + row.comp;
      const double f = mandel_factor(row.comp) / row.sigma;
      stiffness_block(i, runs[row.run].shear_rate, f * B.scale.row(mr));
      A.block(i, long(K), 1, long(K)) = o.fit_pressure ? Eigen::MatrixXd(f * B.pressure.row(mr))
                                                       : Eigen::MatrixXd::Zero(1, long(K));
      A.block(i, long(2 * K), 1, long(nray)) = f * B.onset.row(mr) * ray_vecs;
      A(i, visc_col) = o.fit_viscosity ? f * B.viscous(mr) : 0.0;
      b(i) = row.value / row.sigma;
    }
    // The run-to-run scatter (10.9): each run's rows whitened by (I + s^2 u u^T)^(-1/2), u the t0
    // model over the errors, i.e. x -> x + alpha (u^T x / |u|^2) u.
    for (const RunWhitening& w : whitening) {
      if (w.alpha == 0.0)
        continue;
      auto Ab = A.middleRows(w.start, w.rows);
      const Eigen::RowVectorXd proj = w.unit.transpose() * Ab;
      Ab += w.alpha * w.unit * proj;
      auto bb = b.segment(w.start, w.rows);
      bb += (w.alpha * w.unit.dot(bb)) * w.unit;
    }
  };
  // Variable projection (docs/theory.md 10.1): for given unloading rates u_k and 1/c_S the
  // spectrum is linear in (g_k, t_r), solved by NNLS; a projected Levenberg-Marquardt over the
  // free (u_k >= 0, 1/c_S > 0) outside, with the Jacobian of the projected residual (NNLS active
  // set fixed) by forward differences and Marquardt's diagonal scaling (scale-free in the rates).
  std::vector<std::size_t> qfree; // indices into the q block
  for (std::size_t k = 0; k < ns; ++k)
    if (o.fit_unloading)
      qfree.push_back(k);
  if (o.fit_stress_weissenberg)
    qfree.push_back(ns);
  for (std::size_t k = 0; k < ns; ++k)
    if (o.fit_unloading && (c.short_rate_slopes || c.strain_unloading))
      qfree.push_back(ns + 1 + k); // the unloading slopes u1_k, or U_j
  const long nf = long(qfree.size());
  double rate_scale = 1.0, max_rate = 0.0;
  for (const auto& r : runs)
    max_rate = std::max(max_rate, r.shear_rate);
  for (std::size_t k = 0; k < ns; ++k) // the largest short population rate of the runs
    rate_scale = std::max(rate_scale, theta(long(k)) + theta(long(2 * ns + 3 + k)) * max_rate);
  // Bounds: u_k in [0, 1e3/width_k] (beyond ~10/width a bin is in local equilibrium, where
  // the spectrum only measures g_k/u_k and q_k/u_k: the cap keeps that flat direction from
  // drifting to infinity), 1/c_S in [1e-6/c_s, inf), u1_k in [0, 1e3/(width_k gamma_dot_max)],
  // U_j in [0, 1e3/(width_j gamma_r)] (the same cap on the decay across a stiffness bin).
  // scale: each variable's natural size for the finite differences (slopes: rates per rate).
  Eigen::VectorXd lower(nf), upper(nf), v(nf), scale(nf); // bounds and the current values
  for (long i = 0; i < nf; ++i) {
    const std::size_t q = qfree[std::size_t(i)];
    const bool slope = q > ns;
    const std::size_t k = slope ? q - ns - 1 : q;
    v(i) = theta(long(n1 + q));
    lower(i) = q != ns ? 0.0 : 1e-6 * theta(long(2 * ns));
    const double per = !slope ? 1.0 : c.strain_unloading ? p.stiffness_strain_rate : max_rate;
    upper(i) = q == ns ? inf : 1e3 / (part.upper(k) - part.lower(k)) / per;
    scale(i) = slope ? rate_scale / max_rate : rate_scale;
    v(i) = std::min(v(i), upper(i));
  }
  auto with_q = [&](const Eigen::VectorXd& values) {
    Eigen::VectorXd th = theta;
    for (long i = 0; i < nf; ++i)
      th(long(n1 + qfree[std::size_t(i)])) = values(i);
    return th;
  };
  struct Projection {
    Eigen::MatrixXd A, G;
    Eigen::VectorXd b, x, r;
    std::vector<int> active; ///< the rows of G that bind
    double chi2 = 0.0;
  };
  auto project = [&](const Eigen::VectorXd& th) {
    Projection P;
    design(th, P.A, P.b, &P.G);
    ConstrainedSolution s = nnls_constrained(P.A, P.b, P.G);
    P.x = std::move(s.x);
    P.active = std::move(s.active);
    P.r = P.A * P.x - P.b;
    P.chi2 = P.r.squaredNorm();
    return P;
  };
  Projection cur = project(with_q(v));
  const double chi2_start = cur.chi2;
  if (no > 0) {
    // With oscillations the residual has several minima in the unloading rates (a bin's g_k/u_k
    // fixed by the spectrum, its u_k above or below each omega): a coordinate search over a
    // log grid from the cap down by 1e6 (half decades), two sweeps, picks the start of the
    // Levenberg-Marquardt iteration (docs/theory.md 10.6).
    for (int sweep = 0; sweep < 2; ++sweep)
      for (long i = 0; i < nf; ++i) {
        if (qfree[std::size_t(i)] >= ns)
          continue;
        for (int gi = 0; gi <= 12; ++gi) {
          Eigen::VectorXd w = v;
          w(i) = std::max(lower(i), upper(i) * std::pow(10.0, -0.5 * gi));
          Projection trial = project(with_q(w));
          if (trial.chi2 < cur.chi2) {
            v = w;
            cur = std::move(trial);
          }
        }
      }
  }
  {
    double lambda = 1e-3;
    for (std::size_t it = 0; it < 100 && nf > 0; ++it) {
      c.iterations = it + 1;
      std::vector<int> active;
      for (long j = 0; j < cur.x.size(); ++j)
        if (cur.x(j) > 0.0)
          active.push_back(int(j));
      // The residual of the active set's unconstrained solution, the baseline of the differences:
      // NNLS's own solution differs from it by round-off (its columns are scaled), which over a
      // step of 1e-12 of a rate at its bound 0 would be a derivative of ~1e-3 per row.
      const Eigen::VectorXd r_active =
          cur.A * solve_on(cur.A, cur.b, active, &cur.G, cur.active) - cur.b;
      Eigen::MatrixXd Jq(m2, nf);
      for (long i = 0; i < nf; ++i) {
        const double h = 1e-6 * std::max(v(i), 1e-6 * scale(i));
        Eigen::VectorXd w = v;
        w(i) += h;
        Eigen::MatrixXd Ai, Gi;
        Eigen::VectorXd bi;
        design(with_q(w), Ai, bi, cur.active.empty() ? nullptr : &Gi);
        Jq.col(i) = (Ai * solve_on(Ai, bi, active, &Gi, cur.active) - bi - r_active) / h;
      }
      const Eigen::VectorXd grad = Jq.transpose() * cur.r;
      // Variables at their bound with the gradient pushing outwards stay there this iteration.
      std::vector<long> F;
      for (long i = 0; i < nf; ++i)
        if ((v(i) > lower(i) || grad(i) < 0.0) && (v(i) < upper(i) || grad(i) > 0.0))
          F.push_back(i);
      if (F.empty())
        break;
      Eigen::MatrixXd JF(m2, long(F.size()));
      for (std::size_t a = 0; a < F.size(); ++a)
        JF.col(long(a)) = Jq.col(F[a]);
      const Eigen::MatrixXd N = JF.transpose() * JF;
      const Eigen::VectorXd gF = JF.transpose() * cur.r;
      bool accepted = false, converged = false;
      while (lambda < 1e12) {
        Eigen::MatrixXd M = N;
        for (long i = 0; i < M.rows(); ++i)
          M(i, i) += lambda * std::max(N(i, i), 1e-12 * (1.0 + N.diagonal().maxCoeff()));
        const Eigen::VectorXd d = -M.ldlt().solve(gF);
        Eigen::VectorXd trial = v;
        for (std::size_t a = 0; a < F.size(); ++a)
          trial(F[a]) = std::clamp(v(F[a]) + d(long(a)), lower(F[a]), upper(F[a]));
        const double step =
            ((trial - v).cwiseQuotient((v.cwiseAbs().array() + 1e-6 * scale.array()).matrix()))
                .cwiseAbs()
                .maxCoeff();
        if (step < 1e-12) {
          converged = true;
          break;
        }
        Projection next = project(with_q(trial));
        if (next.chi2 < cur.chi2) {
          // Relative to chi2 and, for data without noise (chi2 -> 0), to the start's chi2.
          converged = cur.chi2 - next.chi2 < 1e-8 * next.chi2 + 1e-20 * chi2_start || step < 1e-10;
          v = trial;
          cur = std::move(next);
          lambda = std::max(lambda / 3.0, 1e-12);
          accepted = true;
          break;
        }
        lambda *= 4.0;
      }
      if (!accepted || converged)
        break;
    }
  }
  theta = with_q(v);
  if (!o.fit_stress_weissenberg)
    theta(long(n1 + ns)) = theta(long(2 * ns)); // c_S = c_s (written as "c_s")
  for (long i = 0; i < nf; ++i)
    if (v(i) <= lower(i) || v(i) >= upper(i)) // at a bound
      c.at_bound[n1 + qfree[std::size_t(i)]] = true;
  cur = project(theta);
  for (int i : cur.active)
    c.flow_binding.push_back(flow_rates[std::size_t(i + 1)]);
  const Eigen::VectorXd& x2 = cur.x;
  const Eigen::MatrixXd& A = cur.A;
  std::vector<int> free;
  for (long i = 0; i < x2.size(); ++i) {
    theta(long(lin) + i) = x2(i);
    if (x2(i) > 0.0)
      free.push_back(int(i));
    else
      c.at_bound[lin + std::size_t(i)] = true;
  }
  // The joint Jacobian of the weighted residual at the solution in the stage-2 parameters that
  // are free: (u_k, 1/c_S) not at a bound (central differences at fixed g_k, t_r) and the free
  // (g_k, t_r) (the design columns). Columns scaled to unit norm for the inverse.
  std::vector<long> p2; // indices into theta
  for (long i = 0; i < nf; ++i)
    if (!c.at_bound[n1 + qfree[std::size_t(i)]])
      p2.push_back(long(n1 + qfree[std::size_t(i)]));
  const std::size_t nqf = p2.size();
  for (int j : free)
    p2.push_back(long(lin) + j);
  // The joint Jacobian in all of p2 first (rates by central differences, the linear parameters
  // by their columns), and the binding flow-curve constraints' Jacobian H, G_i(q) x = 0
  // linearized in (rates, free linear parameters).
  const long np2 = long(p2.size()), nact = long(cur.active.size());
  Eigen::MatrixXd Jfull(m2, np2), H = Eigen::MatrixXd::Zero(nact, np2);
  for (std::size_t i = 0; i < nqf; ++i) {
    const double v = theta(p2[i]), h = 1e-5 * v;
    Eigen::VectorXd tp = theta, tm = theta;
    tp(p2[i]) += h;
    tm(p2[i]) -= h;
    Eigen::MatrixXd Ap, Am, Gp, Gm;
    Eigen::VectorXd bp, bm;
    design(tp, Ap, bp, nact > 0 ? &Gp : nullptr);
    design(tm, Am, bm, nact > 0 ? &Gm : nullptr);
    Jfull.col(long(i)) = (Ap - Am) * x2 / (2.0 * h);
    for (long a = 0; a < nact; ++a)
      H(a, long(i)) =
          (Gp.row(cur.active[std::size_t(a)]) - Gm.row(cur.active[std::size_t(a)])).dot(x2) /
          (2.0 * h);
  }
  for (std::size_t i = 0; i < free.size(); ++i) {
    Jfull.col(long(nqf + i)) = A.col(free[i]);
    for (long a = 0; a < nact; ++a)
      H(a, long(nqf + i)) = cur.G(cur.active[std::size_t(a)], free[i]);
  }
  // The binding constraints hold the parameters on the null space of H: p = p* + T y
  // (docs/theory.md 10.7); the covariance is that of y mapped back. Without them T = I.
  Eigen::MatrixXd T = Eigen::MatrixXd::Identity(np2, np2);
  if (nact > 0) {
    std::vector<int> rows(static_cast<std::size_t>(nact)), all(static_cast<std::size_t>(np2));
    for (long a = 0; a < nact; ++a)
      rows[std::size_t(a)] = int(a);
    for (long i = 0; i < np2; ++i)
      all[std::size_t(i)] = int(i);
    T = null_space_on(H, rows, all);
  }
  const Eigen::MatrixXd J2 = Jfull * T;
  Residual res2{"stress spectrum S_k, 6 components per bin and run"};
  res2.points = std::size_t(ms);
  res2.parameters = std::size_t(J2.cols());
  res2.chi2 = cur.r.head(ms).squaredNorm();
  Residual res_osc{"oscillatory moduli G', G'' (stage 2, shares its parameters)"};
  Residual res_loss{"oscillatory loss modulus G'' (check, not fitted)"};
  res_loss.fitted = false;
  res_osc.points = std::size_t(per) * no;
  res_osc.chi2 = cur.r.tail(per * long(no)).squaredNorm();
  if (per == 1)
    res_osc.quantity = "oscillatory storage modulus G' (stage 2, shares its parameters)";
  const long dof2 = m2 - long(J2.cols());
  const double birge2 = dof2 > 0 ? std::max(1.0, cur.chi2 / double(dof2)) : 1.0;
  // (J^T J)^-1 J^T: the linear response of the stage-2 parameters to the residual.
  Eigen::MatrixXd response = Eigen::MatrixXd::Zero(long(p2.size()), m2);
  Eigen::MatrixXd C2 = Eigen::MatrixXd::Zero(long(n2), long(n2));
  if (J2.cols() > 0) {
    Eigen::VectorXd colscale(J2.cols());
    Eigen::MatrixXd Js = J2;
    for (long i = 0; i < Js.cols(); ++i) {
      colscale(i) = Js.col(i).norm() > 0.0 ? Js.col(i).norm() : 1.0;
      Js.col(i) /= colscale(i);
    }
    // (Js^T Js)^-1 by its eigendecomposition, singular values floored at 1e-8 of the largest:
    // a direction the data do not constrain (e.g. g_k and u_k of a bin in local equilibrium,
    // where only g_k/u_k is measured) gets a variance ~1e16 times the best one instead of a
    // breakdown.
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(Js.transpose() * Js);
    Eigen::VectorXd ev = es.eigenvalues();
    const double floor = 1e-16 * std::max(ev.maxCoeff(), 1e-300);
    for (long i = 0; i < ev.size(); ++i) {
      if (ev(i) < floor)
        ++c.unresolved_directions;
      ev(i) = 1.0 / std::max(ev(i), floor);
    }
    const Eigen::MatrixXd inv = es.eigenvectors() * ev.asDiagonal() * es.eigenvectors().transpose();
    const Eigen::MatrixXd Cy =
        colscale.cwiseInverse().asDiagonal() * inv * colscale.cwiseInverse().asDiagonal();
    const Eigen::MatrixXd Cs = T * Cy * T.transpose();
    response = T * Cy * J2.transpose();
    for (std::size_t a = 0; a < p2.size(); ++a)
      for (std::size_t bb = 0; bb < p2.size(); ++bb)
        C2(p2[a] - long(n1), p2[bb] - long(n1)) = Cs(long(a), long(bb)) * birge2;
  }
  // Propagation of stage 1: d theta_2 / d theta_1 = -(J^T J)^-1 J^T dr/d theta_1 (Gauss-Newton;
  // the residual's derivative at fixed stage-2 parameters by central differences at 1e-3
  // standard errors).
  Eigen::MatrixXd Jac = Eigen::MatrixXd::Zero(long(n2), long(n1));
  for (std::size_t i = 0; i < n1 && !p2.empty(); ++i) {
    const double s = std::sqrt(C1(long(i), long(i)));
    if (!(s > 0.0))
      continue;
    const double step = 1e-3 * s;
    Eigen::VectorXd tp = theta, tm = theta;
    tp(long(i)) += step;
    tm(long(i)) -= step;
    if (!o.fit_stress_weissenberg && i == 2 * ns) { // c_S follows c_s
      tp(long(n1 + ns)) += step;
      tm(long(n1 + ns)) -= step;
    }
    Eigen::MatrixXd Ap, Am;
    Eigen::VectorXd bp, bm;
    design(tp, Ap, bp);
    design(tm, Am, bm);
    const Eigen::VectorXd dr = (Ap - Am) * x2 / (2.0 * step);
    const Eigen::VectorXd d = -response * dr;
    for (std::size_t a = 0; a < p2.size(); ++a)
      Jac(p2[a] - long(n1), long(i)) = d(long(a));
  }
  if (!o.fit_stress_weissenberg) // 1/c_S = 1/c_s exactly
    Jac(long(ns), long(2 * ns)) = 1.0;
  Eigen::MatrixXd C = Eigen::MatrixXd::Zero(long(n), long(n));
  C.topLeftCorner(long(n1), long(n1)) = C1;
  C.block(long(n1), 0, long(n2), long(n1)) = Jac * C1;
  C.block(0, long(n1), long(n1), long(n2)) = (Jac * C1).transpose();
  C.bottomRightCorner(long(n2), long(n2)) = C2 + Jac * C1 * Jac.transpose();
  c.theta = theta;
  c.covariance = C;
  c.residuals.push_back(res2);

  // ---- the calibrated law
  {
    Parameters q = c.parameters_of(theta);
    q.fabric = p.fabric;
    p = q;
    p.validate();
  }
  // Falling short rates that reach 0 not far beyond the data (docs/theory.md 3.2).
  for (std::size_t k = 0; k < ns && c.short_rate_slopes && !(p.slope_limit_rate > 0.0); ++k)
    for (const auto& [r0, r1, what] :
         {std::tuple{p.population_rate[k], p.population_rate_slope[k], "population rate"},
          std::tuple{p.stress_rate[k], p.stress_rate_slope[k], "stress rate"}})
      if (r1 < 0.0 && r0 > 0.0 && -r0 / r1 < 2.0 * max_rate)
        c.notes.push_back("bin " + std::to_string(k) + ": the " + what + " falls to 0 at " +
                          "gamma_dot = " + show(-r0 / r1, 3) +
                          " (below twice the fastest run; --slope-limit fastest holds it there)");
  auto se = [&](std::size_t i) { return std::sqrt(std::max(0.0, C(long(i), long(i)))); };
  for (std::size_t k = 0; k < ns; ++k) {
    c.population_rate_error.push_back(se(k));
    const long b = long(ns + k), u = long(n1 + k);
    c.stress_rate_error.push_back(std::sqrt(std::max(0.0, C(b, b) + C(u, u) + 2.0 * C(b, u))));
    c.break_stress_rate.push_back(theta(b));
    c.break_stress_rate_error.push_back(se(std::size_t(b)));
    c.unloading_rate.push_back(theta(u));
    c.unloading_rate_error.push_back(se(std::size_t(u)));
    const long u1 = long(n1 + ns + 1 + k);
    if (c.strain_unloading) {
      c.unloading_per_strain.push_back(theta(u1));
      c.unloading_per_strain_error.push_back(se(std::size_t(u1)));
    }
    if (c.short_rate_slopes) {
      c.population_rate_slope_error.push_back(se(2 * ns + 3 + k));
      const long b1 = long(3 * ns + 3 + k);
      const double w = c.strain_unloading ? 0.0 : 1.0; // U_j is not a slope of bin k's rate
      c.stress_rate_slope_error.push_back(
          std::sqrt(std::max(0.0, C(b1, b1) + w * (C(u1, u1) + 2.0 * C(b1, u1)))));
      c.break_stress_rate_slope.push_back(theta(b1));
      c.break_stress_rate_slope_error.push_back(se(std::size_t(b1)));
      c.unloading_rate_slope.push_back(w * theta(u1));
      c.unloading_rate_slope_error.push_back(w * se(std::size_t(u1)));
    }
  }
  for (std::size_t k = 0; k < K; ++k)
    c.stiffness_scale_error.push_back(se(lin + k));
  for (std::size_t k = 0; k < K; ++k)
    c.pressure_rate_error.push_back(se(lin + K + k));
  c.viscosity_error = se(lin + std::size_t(visc_col));
  for (std::size_t k = 0; k < nfast; ++k)
    c.stiffness_scale_fast_error.push_back(se(lin + std::size_t(fast_col) + k));
  {
    const double x = theta(long(2 * ns)), sx = se(2 * ns);
    c.c_s_error = sx / (x * x);
    c.c_s_lo = 1.0 / (x + z * sx);
    c.c_s_hi = x - z * sx > 0.0 ? 1.0 / (x - z * sx) : inf;
    const double xS = theta(long(n1 + ns)), sS = se(n1 + ns);
    c.c_S_error = sS / (xS * xS);
    c.c_S_lo = 1.0 / (xS + z * sS);
    c.c_S_hi = xS - z * sS > 0.0 ? 1.0 / (xS - z * sS) : inf;
    c.formation_coefficient_error = p.formation_coefficient * se(2 * ns + 1);
    c.formation_exponent_error = se(2 * ns + 2);
  }
  for (int a = 0; a < 3; ++a)
    for (int bb = 0; bb < 3; ++bb) {
      double v = 0.0;
      for (std::size_t r = 0; r < nray; ++r)
        for (std::size_t s = 0; s < nray; ++s)
          v += c.onset_rays[r](a, bb) * c.onset_rays[s](a, bb) *
               C(long(lin + 2 * K + r), long(lin + 2 * K + s));
      c.onset_error(a, bb) = std::sqrt(std::max(0.0, v));
    }

  // ---- checks the fit did not use, noise-limited bins, the report
  std::vector<SteadySpectrum> model;
  for (std::size_t j = 0; j < J; ++j)
    model.push_back(spectrum_of(p, runs[j].shear_rate, c.unit_stiffness));
  Residual res_n{"population n_k (check: steady state of the fitted rates and formation)"};
  res_n.fitted = false;
  Residual res_d{"dashpot part of S_k against the law's onset part (check)"};
  res_d.fitted = false;
  std::vector<SteadyBasis> onset_basis;
  for (std::size_t j = 0; j < J; ++j)
    onset_basis.push_back(steady_basis(inputs_of(p, runs[j].shear_rate, nullptr)));
  std::vector<double> bin_chi2(K, 0.0);
  std::vector<std::size_t> bin_points(K, 0);
  for (const auto& row : data.rows) {
    const Mat3& M = model[row.run].S[row.bin];
    const double r = (M(comp_i[row.comp], comp_j[row.comp]) - row.value) / row.sigma;
    bin_chi2[row.bin] += r * r;
    ++bin_points[row.bin];
  }
  for (std::size_t j = 0; j < J; ++j)
    for (std::size_t k = 0; k < K; ++k) {
      if (usable(runs[j].n[k], runs[j].n_error[k])) {
        res_n.chi2 += std::pow((model[j].n[k] - runs[j].n[k]) / runs[j].n_error[k], 2);
        ++res_n.points;
      }
      if (runs[j].S_dashpot.size() == K && runs[j].S_dashpot_error.size() == K) {
        const Mat3 on = mandel::mat(onset_basis[j].onset.block(6 * long(k), 0, 6, 6) *
                                    mandel::vec(p.onset_stress));
        for (int cc = 0; cc < 6; ++cc) {
          const int a = comp_i[cc], bb = comp_j[cc];
          const double v = 0.5 * (runs[j].S_dashpot[k](a, bb) + runs[j].S_dashpot[k](bb, a));
          const double e =
              0.5 * (runs[j].S_dashpot_error[k](a, bb) + runs[j].S_dashpot_error[k](bb, a));
          if (usable(v, e)) {
            res_d.chi2 += std::pow((on(a, bb) - v) / e, 2);
            ++res_d.points;
          }
        }
      }
    }
  c.residuals.push_back(res_n);
  c.residuals.push_back(res_d);
  if (no > 0)
    c.residuals.push_back(res_osc);
  // The law's moduli at the oscillation periods with errors from the covariance (central
  // differences of the parameter vector at 1e-4 relative).
  c.oscillations = o.oscillations;
  for (const OscillationRun& x : o.oscillations) {
    auto g = [&](const Eigen::VectorXd& th) {
      Parameters q = c.parameters_of(th);
      const Eigen::VectorXcd b = modulus_basis(q, c.unit_stiffness, x.reference_rate, x.period);
      return q.viscosity * viscous_modulus_basis(q, c.unit_stiffness, x.reference_rate, x.period) +
             stiffness_modulus(q, b, x.reference_rate);
    };
    const cd g0 = g(theta);
    Eigen::VectorXd jr = Eigen::VectorXd::Zero(long(n)), ji = jr;
    for (long i = 0; i < long(n); ++i) {
      if (!(C(i, i) > 0.0))
        continue;
      const double h = 1e-4 * std::max(std::abs(theta(i)), std::sqrt(C(i, i)));
      Eigen::VectorXd tp = theta, tm = theta;
      tp(i) += h;
      tm(i) -= h;
      const cd d = (g(tp) - g(tm)) / (2.0 * h);
      jr(i) = d.real();
      ji(i) = d.imag();
    }
    c.modulus.push_back(g0);
    c.modulus_error.push_back(
        cd(std::sqrt(std::max(0.0, jr.dot(C * jr))), std::sqrt(std::max(0.0, ji.dot(C * ji)))));
    res_loss.chi2 += std::pow((g0.imag() - x.loss) / x.loss_error, 2);
    ++res_loss.points;
  }
  if (no > 0 && per == 1)
    c.residuals.push_back(res_loss);

  c.noise_limited.assign(K, false);
  for (std::size_t k = 0; k < K; ++k) {
    double best = inf;
    for (const auto& r : runs)
      if (r.S[k].norm() > 0.0 && r.S_error[k].allFinite())
        best = std::min(best, r.S_error[k].norm() / r.S[k].norm());
    // g_k compatible with 0 (at either node when the stiffness depends on the rate)
    const double g = theta(long(lin + k)), sg = se(lin + k);
    bool zero = c.at_bound[lin + k] || g - z * sg <= 0.0;
    if (nfast > 0) {
      const std::size_t f = lin + std::size_t(fast_col) + k;
      zero = zero || c.at_bound[f] || theta(long(f)) - z * se(f) <= 0.0;
    }
    c.noise_limited[k] = !(best <= o.noise_limit) || zero;
  }
  for (std::size_t j = 0; j < J; ++j)
    for (std::size_t k = 0; k < K; ++k) {
      const Mat3& S = model[j].S[k];
      const double top =
          Eigen::SelfAdjointEigenSolver<Mat3>(S, Eigen::EigenvaluesOnly).eigenvalues().maxCoeff();
      if (top > 1e-9 * S.norm() && S.norm() > 0.0)
        c.notes.push_back("gamma_dot = " + show(runs[j].shear_rate) + ", bin " + std::to_string(k) +
                          ": the fitted steady stress has a tensile principal value " +
                          show(top, 3) + " (the law's tension clamp will change it there)");
    }
  for (std::size_t j = 0; j < J; ++j)
    if (std::isfinite(runs[j].c_s_tail))
      c.notes.push_back(runs[j].source +
                        ": tail fit of P_g gives c_s = " + show(runs[j].c_s_tail, 4) + " [" +
                        show(runs[j].c_s_tail_lo, 4) + ", " + show(runs[j].c_s_tail_hi, 4) +
                        "] (fitted from the breakage rates: " + show(p.c_s, 4) + ")");

  // The fitted law's steady flow curve (a check, docs/theory.md 10.7): a law whose stress falls
  // with the rate is rate-weakening where the Couette cell shears slowly.
  c.flow = flow_curve(p, flow_rates); // the rates the constraints were held at
  // A fall below 1e-6 of the stress is the closed form's round-off at the lowest rates.
  if (c.flow.shear_drop > 1e-6)
    c.notes.push_back("the steady sigma_xz falls with the rate by " +
                      show(100.0 * c.flow.shear_drop, 3) +
                      "% from gamma_dot = " + show(c.flow.shear_drop_from, 3) + " to " +
                      show(c.flow.shear_drop_to, 3) + ": rate weakening (docs/theory.md 10.7)");
  if (c.flow.pressure_drop > 1e-6)
    c.notes.push_back("the steady pressure falls with the rate by " +
                      show(100.0 * c.flow.pressure_drop, 3) +
                      "% from gamma_dot = " + show(c.flow.pressure_drop_from, 3) + " to " +
                      show(c.flow.pressure_drop_to, 3) + " (docs/theory.md 10.7)");

  std::ostringstream rep;
  rep << "enduring fit: " << J << " run file(s) at gamma_dot =";
  for (double g : c.shear_rates)
    rep << " " << show(g, 4);
  rep << "\n  partition " << part.to_string() << ": " << K << " bins, " << ns << " short, "
      << long_bins << " long (from age " << show(part.lower(ns)) << ")\n"
      << "  model: " << to_string(p.stiffness) << " stiffness, " << to_string(p.objective_rate)
      << " rate; intervals at " << show(100 * o.confidence, 3) << "%\n\n";
  rep << "  quantity                                                         points  params  "
         "chi2/dof\n";
  for (const Residual& r : c.residuals) {
    const double pd = r.fitted ? r.per_dof() : (r.points ? r.chi2 / double(r.points) : nan);
    rep << "  " << std::left << std::setw(66) << r.quantity << std::right << std::setw(6)
        << r.points << std::setw(8) << r.parameters << std::setw(10)
        << (std::isfinite(pd) ? show(pd, 3) : "-") << "\n";
  }
  rep << "  (chi2/dof > 1 scales that quantity's covariance; checks: chi2 per point)\n\n";
  rep << "  c_s = " << show(p.c_s, 5) << " +- " << show(c.c_s_error, 3) << "  ["
      << show(c.c_s_lo, 5) << ", " << show(c.c_s_hi, 5) << "]\n";
  if (c.fit_stress_weissenberg)
    rep << "  c_S = " << show(p.c_S, 5) << " +- " << show(c.c_S_error, 3) << "  ["
        << show(c.c_S_lo, 5) << ", " << show(c.c_S_hi, 5)
        << "]  (long-age stress loss gamma_dot_eq/c_S)\n";
  else
    rep << "  c_S = c_s (not fitted)\n";
  rep << "  stage 2: " << (c.fit_unloading ? "unloading rates fitted" : "no unloading rates")
      << ", " << c.iterations << " Levenberg-Marquardt iterations, " << c.unresolved_directions
      << " parameter combinations not constrained by the data (singular value < 1e-8)\n";
  if (c.replicates.groups > 0)
    rep << "  run-to-run scatter from " << c.replicates.runs << " runs at " << c.replicates.groups
        << " shear rate(s): sigma_xz " << show(100.0 * c.replicates.shear, 3) << "%, pressure "
        << show(100.0 * c.replicates.pressure, 3) << "% beyond the runs' own jackknife ("
        << show(100.0 * c.replicates.jackknife, 3) << "% on sigma_xz)\n";
  rep << "  common relative error of each run's spectrum (run-to-run scatter, docs/theory.md "
         "10.9): "
      << (c.run_scatter > 0.0       ? show(100.0 * c.run_scatter, 3) + "%"
          : c.replicates.groups > 0 ? "none (--run-scatter replicates would use " +
                                          show(100.0 * c.replicates.value, 3) + "%)"
                                    : std::string("none"))
      << "\n";
  rep << "  formation nu = " << show(p.formation_coefficient, 5) << " (+- "
      << show(c.formation_coefficient_error, 3) << ") gamma_dot_eq^"
      << show(p.formation_exponent, 4) << " (+- " << show(c.formation_exponent_error, 3)
      << ") contacts/volume/time\n";
  {
    const FlowCurve& f = c.flow;
    rep << "  steady flow curve on [" << show(f.rate.front(), 3) << ", " << show(f.rate.back(), 3)
        << "] (" << f.rate.size() << " rates): sigma_xz " << show(f.shear.front(), 4) << " to "
        << show(f.shear.back(), 4) << ", largest fall " << show(100.0 * f.shear_drop, 3)
        << "%; pressure " << show(f.pressure.front(), 4) << " to " << show(f.pressure.back(), 4)
        << ", largest fall " << show(100.0 * f.pressure_drop, 3) << "%\n";
    if (o.monotone_flow_curve) {
      rep << "  flow curve held non-decreasing (d ln sigma_xz / d ln gamma_dot >= "
          << show(o.flow_curve_min_slope, 3) << " at those rates): ";
      if (c.flow_binding.empty())
        rep << "no constraint binds\n";
      else {
        rep << c.flow_binding.size() << " constraints bind, at gamma_dot =";
        for (double r : c.flow_binding)
          rep << " " << show(r, 3);
        rep << "\n";
      }
    }
  }
  rep << "  contact viscosity eta = " << show(p.viscosity, 5) << " +- "
      << show(c.viscosity_error, 3)
      << (o.fit_viscosity ? " (Kelvin-Voigt dashpots, fitted)" : " (not fitted: --viscosity none)")
      << "\n";
  rep << "  onset stress per contact per unit gamma_dot_eq (xx yy zz yz xz xy):";
  for (int cc = 0; cc < 6; ++cc)
    rep << " " << show(p.onset_stress(comp_i[cc], comp_j[cc]), 4) << "+-"
        << show(c.onset_error(comp_i[cc], comp_j[cc]), 2);
  const bool gfast = c.rate_dependent_stiffness;
  rep << "\n\n  bin  ages              n (first run)  1/tau_g          1/tau_S breaks   "
         "unloading u_k        "
      << (gfast ? "g_k at the slowest -> fastest run         " : "g_k                   ")
      << "q_k                   S chi2/pts  note\n";
  for (std::size_t k = 0; k < K; ++k) {
    std::ostringstream ages, rg, rs, ru, g, qq;
    ages << "[" << show(part.lower(k), 3) << ", " << (k + 1 == K ? "inf" : show(part.upper(k), 3))
         << ")";
    if (k < ns) {
      rg << show(p.population_rate[k], 4) << "+-" << show(c.population_rate_error[k], 2);
      rs << show(c.break_stress_rate[k], 4) << "+-" << show(c.break_stress_rate_error[k], 2);
      ru << show(c.unloading_rate[k], 4) << "+-" << show(c.unloading_rate_error[k], 2);
    } else {
      rg << "gd/c_s";
      rs << "-";
      ru << (c.fit_stress_weissenberg ? "gd/c_S" : "gd/c_s");
    }
    g << show(p.stiffness_scale[k], 4) << "+-" << show(c.stiffness_scale_error[k], 2);
    if (gfast)
      g << " -> " << show(p.stiffness_scale_fast[k], 4) << "+-"
        << show(c.stiffness_scale_fast_error[k], 2);
    qq << show(p.pressure_rate_of(k), 4) << "+-" << show(c.pressure_rate_error[k], 2);
    rep << "  " << std::left << std::setw(5) << k << std::setw(18) << ages.str() << std::setw(15)
        << show(runs[0].n[k], 4) << std::setw(17) << rg.str() << std::setw(17) << rs.str()
        << std::setw(21) << ru.str() << std::setw(gfast ? 44 : 22) << g.str() << std::setw(22)
        << qq.str() << std::setw(12)
        << (bin_points[k] ? show(bin_chi2[k] / double(bin_points[k]), 3) : "-")
        << (c.noise_limited[k] ? "noise-limited" : "")
        << (c.at_bound[lin + k] ? " (g = 0 bound)" : "") << std::right << "\n";
  }
  if (c.short_rate_slopes) {
    const auto [lo, hi] = std::minmax_element(c.shear_rates.begin(), c.shear_rates.end());
    rep << "\n  short-age rates r0 + r1 gamma_dot_eq: slopes r1 and the rates at the slowest and "
           "fastest run (gamma_dot = "
        << show(*lo, 3) << ", " << show(*hi, 3) << ")\n  bin  r1 of 1/tau_g      1/tau_g at "
        << "slowest, fastest   r1 of b_k (breaks)   r1 of u_k (unloading)  1/tau_S at slowest, "
           "fastest\n";
    for (std::size_t k = 0; k < ns; ++k) {
      std::ostringstream a, b, d, u, e;
      a << show(p.population_rate_slope[k], 4) << "+-" << show(c.population_rate_slope_error[k], 2);
      b << show(p.population_rate_at(k, *lo), 4) << ", " << show(p.population_rate_at(k, *hi), 4);
      d << show(c.break_stress_rate_slope[k], 4) << "+-"
        << show(c.break_stress_rate_slope_error[k], 2);
      u << show(c.unloading_rate_slope[k], 4) << "+-" << show(c.unloading_rate_slope_error[k], 2);
      e << show(p.stress_rate_at(k, *lo), 4) << ", " << show(p.stress_rate_at(k, *hi), 4);
      rep << "  " << std::left << std::setw(5) << k << std::setw(19) << a.str() << std::setw(28)
          << b.str() << std::setw(21) << d.str() << std::setw(23) << u.str() << e.str()
          << std::right << "\n";
    }
  }
  if (c.strain_unloading) {
    rep << "\n  unloading per unit strain U_j of the stiffness bins (strain since formation / "
           "gamma_r in the bin's ages, gamma_r = "
        << show(p.stiffness_strain_rate, 4)
        << "; docs/theory.md 3.3d): stress lost at U_j gamma_dot_eq\n  bin  U_j\n";
    for (std::size_t k = 0; k < ns; ++k)
      rep << "  " << std::left << std::setw(5) << k << std::right
          << show(c.unloading_per_strain[k], 4) << "+-" << show(c.unloading_per_strain_error[k], 2)
          << (c.at_bound[n1 + ns + 1 + k] ? "  (bound)" : "") << "\n";
    rep << "  bins " << ns << " ... " << K - 1 << ": U_" << ns - 1 << "\n";
  }
  std::string limited;
  for (std::size_t k = 0; k < K; ++k)
    if (c.noise_limited[k])
      limited += (limited.empty() ? "" : ", ") + std::to_string(k);
  rep << "\n  noise-limited bins (relative error of S above " << show(o.noise_limit)
      << " in every run, or g_k compatible with 0): " << (limited.empty() ? "none" : limited)
      << "\n";
  for (const auto& note : c.notes)
    rep << "  note: " << note << "\n";
  for (std::size_t j = 0; j < no; ++j) {
    const OscillationRun& x = o.oscillations[j];
    rep << "  oscillation T = " << show(x.period, 4)
        << " (about gamma_dot = " << show(x.reference_rate, 3) << ", " << x.cycles
        << " cycles): G' data " << show(x.storage, 5) << " +- " << show(x.storage_error, 2)
        << ", law " << show(c.modulus[j].real(), 5) << " +- " << show(c.modulus_error[j].real(), 2)
        << "; G'' data " << show(x.loss, 5) << " +- " << show(x.loss_error, 2) << ", law "
        << show(c.modulus[j].imag(), 5) << " +- " << show(c.modulus_error[j].imag(), 2) << "\n";
  }
  if (no == 0)
    rep << "  no oscillation datum (--oscillation): the stiffness scales of bins in local "
           "equilibrium (u_k at its cap) are measured only as g_k/u_k, so the law's "
           "high-frequency modulus is not calibrated\n";
  if (o.c_p_source.empty())
    rep << "  not calibrated (steady shear cannot measure them): c_p = " << show(p.c_p)
        << ", c_f = " << show(p.c_f) << " (Eqs. 24-25; --c-p, --c-f, --perturbed)\n";
  else
    rep << "  c_p = " << show(p.c_p) << ", c_f = " << show(p.c_f) << ": " << o.c_p_source << "\n";
  c.report = rep.str();
  return c;
}

// -------------------------------------------------------------------- prediction

Prediction predict(const Calibration& c, double shear_rate) {
  const std::size_t K = c.parameters.bins();
  auto f = [&](const Eigen::VectorXd& th) {
    Parameters q = c.parameters_of(th);
    q.fabric = c.parameters.fabric;
    const SteadySpectrum s = spectrum_of(q, shear_rate, c.unit_stiffness);
    Eigen::VectorXd v(long(6 * K + 1));
    for (std::size_t k = 0; k < K; ++k)
      v.segment<6>(6 * long(k)) = mandel::vec(s.S[k]);
    v(long(6 * K)) =
        q.formation_rate(std::sqrt(shear_rate * shear_rate + q.shear_rate_min * q.shear_rate_min));
    return v;
  };
  const Eigen::VectorXd v0 = f(c.theta);
  Eigen::MatrixXd Jac = Eigen::MatrixXd::Zero(v0.size(), c.theta.size());
  for (long i = 0; i < c.theta.size(); ++i) {
    double s = std::sqrt(std::max(0.0, c.covariance(i, i)));
    if (!(s > 0.0))
      continue;
    // Rates (u_k, 1/c_S) poorly constrained by the data must not turn negative in the step.
    const std::size_t q0 = Calibration::stage1_size(c.short_bins);
    if (std::size_t(i) >= q0 && std::size_t(i) < q0 + Calibration::stage2_rates_size(c.short_bins))
      s = std::min(s, std::abs(c.theta(i)));
    const double h = 1e-3 * s;
    Eigen::VectorXd tp = c.theta, tm = c.theta;
    tp(i) += h;
    tm(i) -= h;
    Jac.col(i) = (f(tp) - f(tm)) / (2.0 * h);
  }
  const Eigen::MatrixXd cov = Jac * c.covariance * Jac.transpose();
  Prediction pr;
  Parameters q = c.parameters;
  pr.value = spectrum_of(q, shear_rate, c.unit_stiffness);
  Eigen::MatrixXd sum = Eigen::MatrixXd::Zero(6, v0.size());
  for (std::size_t k = 0; k < K; ++k) {
    Vec6 e;
    for (int a = 0; a < 6; ++a)
      e(a) = std::sqrt(std::max(0.0, cov(6 * long(k) + a, 6 * long(k) + a)));
    // Mandel shear entries are sqrt2 times the tensor's.
    Mat3 E = Mat3::Zero();
    for (int cc = 0; cc < 6; ++cc)
      E(comp_i[cc], comp_j[cc]) = E(comp_j[cc], comp_i[cc]) = mandel_factor(cc) * e(cc);
    pr.S_error.push_back(E);
    sum.block(0, 6 * long(k), 6, 6).setIdentity();
  }
  const Eigen::MatrixXd tcov = sum * cov * sum.transpose();
  pr.total = sym(pr.value.total());
  for (int cc = 0; cc < 6; ++cc)
    pr.total_error(comp_i[cc], comp_j[cc]) = pr.total_error(comp_j[cc], comp_i[cc]) =
        mandel_factor(cc) * std::sqrt(std::max(0.0, tcov(cc, cc)));
  {
    Eigen::RowVectorXd tr = Eigen::RowVectorXd::Zero(6);
    tr.head(3).setConstant(-1.0 / 3.0);
    pr.pressure = -pr.total.trace() / 3.0;
    pr.pressure_error = std::sqrt(std::max(0.0, (tr * tcov * tr.transpose())(0, 0)));
  }
  pr.formation = v0(long(6 * K));
  pr.formation_error = std::sqrt(std::max(0.0, cov(long(6 * K), long(6 * K))));
  return pr;
}

HeldOutCheck check_held_out(const Calibration& c, const CalibrationRun& run) {
  const std::size_t K = c.parameters.bins();
  if (!(run.partition == c.parameters.partition) || run.S.size() != K || run.S_error.size() != K)
    throw InputError(run.source + ": age partition", run.partition.to_string(),
                     "the partition of the calibration (" + c.parameters.partition.to_string() +
                         ")");
  const Prediction pr = predict(c, run.shear_rate);
  HeldOutCheck h;
  h.shear_rate = run.shear_rate;
  for (std::size_t k = 0; k < K; ++k) {
    if (!(run.S[k].allFinite() && run.S_error[k].allFinite()))
      continue;
    for (int cc = 0; cc < 6; ++cc) {
      const int a = comp_i[cc], b = comp_j[cc];
      const double v = 0.5 * (run.S[k](a, b) + run.S[k](b, a));
      const double e = 0.5 * (run.S_error[k](a, b) + run.S_error[k](b, a));
      if (!usable(v, e))
        continue;
      const double m = pr.value.S[k](a, b), em = pr.S_error[k](a, b);
      h.spectrum_chi2 += (m - v) * (m - v) / (e * e + em * em);
      ++h.spectrum_points;
    }
  }
  const RunTotals data = run_totals(run);
  h.xz = pr.total(0, 2);
  h.xz_data = data.xz;
  h.xz_sigma = std::sqrt(pr.total_error(0, 2) * pr.total_error(0, 2) + data.xz_var);
  h.pressure = pr.pressure;
  h.pressure_data = data.pressure;
  h.pressure_sigma = std::sqrt(pr.pressure_error * pr.pressure_error + data.pressure_var);
  h.formation = pr.formation;
  h.formation_data = run.formation;
  h.formation_sigma = std::sqrt(pr.formation_error * pr.formation_error +
                                run.formation_error * run.formation_error);
  std::ostringstream o;
  auto line = [&](const char* what, double m, double d, double sig) {
    o << "    " << std::left << std::setw(16) << what << std::right << " predicted "
      << std::setw(11) << show(m, 5) << "  data " << std::setw(11) << show(d, 5)
      << "  combined error " << std::setw(10) << show(sig, 3) << "  (pred - data)/error "
      << show((m - d) / sig, 3) << "\n";
  };
  o << "  held out: " << run.source << " (gamma_dot = " << show(run.shear_rate, 4) << ")\n";
  line("total sigma_xz", h.xz, h.xz_data, h.xz_sigma);
  line("pressure", h.pressure, h.pressure_data, h.pressure_sigma);
  line("formation rate", h.formation, h.formation_data, h.formation_sigma);
  o << "    spectrum S_k: chi2/points = " << show(h.spectrum_chi2, 4) << "/" << h.spectrum_points
    << " = " << show(h.spectrum_chi2 / double(std::max<std::size_t>(h.spectrum_points, 1)), 3)
    << " (data and prediction errors combined)\n";
  h.report = o.str();
  return h;
}

// ------------------------------------------------------------------------ law.prm

std::string calibrated_prm(const Calibration& c) {
  const Parameters& p = c.parameters;
  std::string text = to_prm(p);
  auto list = [](const std::vector<double>& v) {
    std::string s;
    for (std::size_t i = 0; i < v.size(); ++i)
      s += (i ? ", " : "") + show(v[i], 3);
    return s;
  };
  auto after = [&](const std::string& key, const std::string& comment) {
    const std::string tag = "  set " + key + " = ";
    const std::size_t at = text.find(tag);
    if (at == std::string::npos)
      return;
    const std::size_t eol = text.find('\n', at);
    text.insert(eol + 1, "  # " + comment + "\n");
  };
  const double pct = 100.0 * c.confidence;
  after("Population rates", "standard errors: " + list(c.population_rate_error));
  after("Stress rates", "= loss through breaks b_k + unloading u_k (docs/theory.md 3.2): b = " +
                            list(c.break_stress_rate) + " (+- " + list(c.break_stress_rate_error) +
                            "), u = " + list(c.unloading_rate) + " (+- " +
                            list(c.unloading_rate_error) +
                            (c.fit_unloading ? ")" : "; not fitted)"));
  after("Stress rates", "standard errors: " + list(c.stress_rate_error));
  if (c.short_rate_slopes) {
    after("Population rate slopes", "standard errors: " + list(c.population_rate_slope_error));
    after("Stress rate slopes", "= slopes of the loss through breaks b1 + of the unloading u1: "
                                "b1 = " +
                                    list(c.break_stress_rate_slope) + " (+- " +
                                    list(c.break_stress_rate_slope_error) +
                                    "), u1 = " + list(c.unloading_rate_slope) + " (+- " +
                                    list(c.unloading_rate_slope_error) + ")");
    after("Stress rate slopes", "standard errors: " + list(c.stress_rate_slope_error));
  }
  if (c.strain_unloading)
    after("Unloading per strain",
          "fitted for the short stiffness bins, the long ones repeat the last (3.3d); standard "
          "errors: " +
              list(c.unloading_per_strain_error));
  after("Long-age Weissenberg number", "standard error " + show(c.c_s_error, 3) + "; " +
                                           show(pct, 3) + "% interval [" + show(c.c_s_lo, 5) +
                                           ", " + show(c.c_s_hi, 5) + "]");
  if (c.fit_stress_weissenberg)
    after("Long-age stress Weissenberg number",
          "standard error " + show(c.c_S_error, 3) + "; " + show(pct, 3) + "% interval [" +
              show(c.c_S_lo, 5) + ", " + show(c.c_S_hi, 5) + "]");
  after("Perturbation population coefficient",
        c.c_p_source.empty() ? "not calibrated: steady shear does not measure c_p, c_f (Eqs. 24-25)"
                             : c.c_p_source);
  after("Stiffness scales", "standard errors: " + list(c.stiffness_scale_error));
  if (c.rate_dependent_stiffness)
    after("Stiffness scales fast", "standard errors: " + list(c.stiffness_scale_fast_error));
  if (c.fit_pressure)
    after("Collisional pressure rates", "standard errors: " + list(c.pressure_rate_error));
  {
    std::string limited;
    for (std::size_t k = 0; k < c.noise_limited.size(); ++k)
      if (c.noise_limited[k])
        limited += (limited.empty() ? "" : ", ") + std::to_string(k);
    if (!limited.empty())
      after("Stiffness scales", "noise-limited bins: " + limited);
  }
  after("Contact viscosity", "standard error " + show(c.viscosity_error, 3));
  after("Rate coefficient", "standard error " + show(c.formation_coefficient_error, 3));
  after("Rate exponent", "standard error " + show(c.formation_exponent_error, 3));
  std::vector<double> onset_err;
  for (int cc = 0; cc < 6; ++cc)
    onset_err.push_back(c.onset_error(comp_i[cc], comp_j[cc]));
  after("Onset stress", "standard errors (xx, yy, zz, yz, xz, xy): " + list(onset_err));
  std::ostringstream head;
  head << "# Calibrated by `enduring fit` (docs/theory.md, \"Calibration\") from:\n";
  for (std::size_t j = 0; j < c.sources.size(); ++j)
    head << "#   " << c.sources[j] << " (gamma_dot = " << show(c.shear_rates[j]) << ")\n";
  head
      << "# Uncertainties: standard errors propagated from the run files' standard errors, in the\n"
      << "# comment after each fitted entry. Residuals and noise-limited bins: the fit report.\n";
  if (c.monotone_flow_curve && !c.flow.rate.empty()) {
    head << "# Steady flow curve held non-decreasing (d ln sigma_xz / d ln gamma_dot >= "
         << show(c.flow_curve_min_slope, 3) << ") at " << c.flow.rate.size() << " rates on ["
         << show(c.flow.rate.front(), 3) << ", " << show(c.flow.rate.back(), 3)
         << "] (docs/theory.md 10.7); ";
    if (c.flow_binding.empty())
      head << "no constraint binds.\n";
    else
      head << c.flow_binding.size() << " bind, at gamma_dot = " << list(c.flow_binding) << ".\n";
  }
  return head.str() + text;
}

} // namespace enduring::law
