#include "coupling/law.hpp"

#include "common/error.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <sstream>

namespace enduring::law {

namespace {

/// w_I w_J: the Mandel weights of a pair of components (exact 2 for two shear components).
double weights(int I, int J) {
  const int shear = (I >= 3) + (J >= 3);
  return shear == 0 ? 1.0 : (shear == 1 ? mandel::sqrt2 : 2.0);
}

std::string join(const std::vector<double>& v) {
  std::ostringstream o;
  o.precision(17);
  for (std::size_t i = 0; i < v.size(); ++i)
    o << (i ? ", " : "") << v[i];
  return o.str();
}

std::string show(double v) {
  std::ostringstream o;
  o.precision(17);
  o << v;
  return o.str();
}

void require(bool ok, const std::string& key, const std::string& value,
             const std::string& allowed) {
  if (!ok)
    throw InputError(key, value, allowed);
}

bool finite_nonnegative(const std::vector<double>& v) {
  return std::all_of(v.begin(), v.end(), [](double x) { return std::isfinite(x) && x >= 0.0; });
}

double max_eigenvalue(const Mat3& s) {
  return Eigen::SelfAdjointEigenSolver<Mat3>(s, Eigen::EigenvaluesOnly).eigenvalues().maxCoeff();
}

/// e^{-x}: the Taylor polynomial for |x| < 1e-3 (remainder x^7/7! < 2e-25, below round-off),
/// which is what most factors of a small step need, std::exp otherwise.
inline double exp_neg(double x) {
  if (std::abs(x) < 1e-3)
    return 1.0 - x * (1.0 - x * (0.5 - x * (1.0 / 6 - x * (1.0 / 24 - x * (1.0 / 120 - x / 720)))));
  return std::exp(-x);
}

/// log(1 + y): the alternating series for |y| < 1e-3 (remainder y^9/9 < 1.2e-28), which is
/// what the ratio of a cohort's ages over a small step needs, std::log1p otherwise.
inline double log1p_small(double y) {
  if (std::abs(y) < 1e-3)
    return y *
           (1.0 - y * (0.5 - y * (1.0 / 3 -
                                  y * (0.25 - y * (0.2 - y * (1.0 / 6 - y * (1.0 / 7 - y / 8)))))));
  return std::log1p(y);
}

/// phi(x) = (1 - e^{-x})/x, accurate near x = 0 (series to x^6 below 1e-3: remainder < 3e-25).
double phi(double x) {
  if (std::abs(x) < 1e-3)
    return 1.0 - x * (0.5 - x * (1.0 / 6 -
                                 x * (1.0 / 24 - x * (1.0 / 120 - x * (1.0 / 720 - x / 5040)))));
  return -std::expm1(-x) / x;
}

/// phi'(x) = (e^{-x}(1 + x) - 1)/x^2.
double dphi(double x) {
  return std::abs(x) < 1e-4 ? -0.5 + x / 3.0 - x * x / 8.0
                            : (std::exp(-x) * (1.0 + x) - 1.0) / (x * x);
}

/// Mandel vector of R^T D R for a symmetric D (the six independent entries only).
Vec6 local_stretching(const Mat3& R, const Mat3& D) {
  const Mat3 DR = D * R;
  auto entry = [&](int i, int j) { return R.col(i).dot(DR.col(j)); };
  Vec6 v;
  v << entry(0, 0), entry(1, 1), entry(2, 2), mandel::sqrt2 * entry(1, 2),
      mandel::sqrt2 * entry(0, 2), mandel::sqrt2 * entry(0, 1);
  return v;
}

/// acc += scale R X R^T for a symmetric X given in Mandel form, acc holding the six spatial
/// components in Mandel order without the sqrt2 (xx, yy, zz, yz, xz, xy): one 3x3 product and
/// six dot products, not two full products.
inline void add_rotated(std::array<double, 6>& acc, const Mat3& R, const Vec6& x, double scale) {
  const Mat3 T = R * mandel::mat(x);
  for (int m = 0; m < 6; ++m)
    acc[std::size_t(m)] += scale * T.row(mandel::row[m]).dot(R.row(mandel::col[m]));
}

// The relative tolerance of every merge and cut decision (docs/theory.md 3.7, "Ties").
constexpr double tie = 1e-9;

// The density of a cohort's contacts over its age span [lo, hi], reconstructed for cutting it
// at bin edges (docs/theory.md 3.7): a truncated exponential f(u) ~ e^{-x u} in u = (a - lo)/w,
// w = hi - lo, whose mean is the cohort's mean age. It is exact for the steady stream through a
// bin whose rates do not depend on age (the contacts that entered earlier have decayed longer),
// and uniform (x = 0) for a cohort whose mean is its midpoint.
//
// exp_mean(x) = int u e^{-xu} / int e^{-xu} over [0, 1] = 1/x - 1/(e^x - 1), and its derivative,
// from one exponential: for x > 0, e = e^{-x}, exp_mean = 1/x - e/(1 - e), exp_mean' = e/(1 -
// e)^2 - 1/x^2; x < 0 by exp_mean(-x) = 1 - exp_mean(x).
void exp_mean_and_derivative(double x, double& g, double& dg) {
  if (std::abs(x) < 1e-3) {
    g = 0.5 - x / 12.0 + x * x * x / 720.0;
    dg = -1.0 / 12.0 + x * x / 240.0;
    return;
  }
  const double y = std::abs(x), e = std::exp(-y), d = 1.0 - e;
  const double gy = 1.0 / y - e / d;
  g = x > 0.0 ? gy : 1.0 - gy;
  dg = e / (d * d) - 1.0 / (y * y);
}

double exp_mean(double x) {
  double g, dg;
  exp_mean_and_derivative(x, g, dg);
  return g;
}

double exp_mean_derivative(double x) {
  double g, dg;
  exp_mean_and_derivative(x, g, dg);
  return dg;
}

// The x whose exp_mean is mu in (0, 1): Newton's method from 1/mu - 1/(1 - mu) (exact in both
// tails, slope -8 against -12 at mu = 1/2), safeguarded by bisection on the bracket. mu is
// clamped to [1e-12, 1 - 1e-12] (x up to ~1e12: all the contacts at one end).
double exp_shape(double mu) {
  mu = std::min(std::max(mu, 1e-12), 1.0 - 1e-12);
  if (std::abs(mu - 0.5) < 1e-15)
    return 0.0;
  double lo = mu < 0.5 ? 0.0 : -2.0 / (1.0 - mu) - 1.0, hi = mu < 0.5 ? 2.0 / mu + 1.0 : 0.0;
  double x = 1.0 / mu - 1.0 / (1.0 - mu);
  for (int i = 0; i < 60; ++i) {
    double g, dg;
    exp_mean_and_derivative(x, g, dg);
    const double f = g - mu; // decreasing in x
    if (std::abs(f) <= 1e-13 * std::min(mu, 1.0 - mu))
      break;
    (f > 0.0 ? lo : hi) = x;
    double next = x - f / dg;
    if (!(next > lo && next < hi))
      next = 0.5 * (lo + hi);
    x = next;
  }
  return x;
}

// ln zeta(y), zeta(y) = (1 - e^{-y})/y = int_0^1 e^{-y u} du; d ln zeta / dy = -exp_mean(y).
double log_zeta(double y) {
  if (std::abs(y) < 1e-6)
    return -0.5 * y + y * y / 24.0;
  if (y > 0.0)
    return std::log(-std::expm1(-y)) - std::log(y);
  return -y + std::log1p(-std::exp(y)) - std::log(-y);
}

// The rotation nearest (w1 R1 + w2 R2)/(w1 + w2) (its polar factor, by Newton's iteration X <-
// (X + X^-T)/2, quadratic from the near-orthogonal start: the frames of neighbouring cohorts
// differ by small angles). Objective: Q R1, Q R2 give Q times the result. Weights 0, equal
// frames or frames too far apart for a mean (det below 1/2) give the heavier one's frame.
Mat3 mean_frame(const Mat3& R1, double w1, const Mat3& R2, double w2) {
  if (!(w1 > 0.0 && w2 > 0.0) || R1 == R2)
    return w2 > w1 ? R2 : R1;
  Mat3 X = (w1 * R1 + w2 * R2) / (w1 + w2);
  if (!(X.determinant() > 0.5))
    return w2 > w1 ? R2 : R1;
  for (int i = 0; i < 8; ++i) {
    const Mat3 next = 0.5 * (X + X.inverse().transpose());
    const double change = (next - X).cwiseAbs().maxCoeff();
    X = next;
    if (change <= 1e-15)
      break;
  }
  return X;
}

// The fraction of an e^{-x u} density on [0, 1] that lies in [u0, u1].
double exp_fraction(double x, double u0, double u1) {
  if (x < 0.0) // reflect: u -> 1 - u
    return exp_fraction(-x, 1.0 - u1, 1.0 - u0);
  if (x < 1e-9)
    return u1 - u0;
  return std::exp(-x * u0) * std::expm1(-x * (u1 - u0)) / std::expm1(-x);
}
} // namespace

std::string to_string(ObjectiveRate r) {
  return r == ObjectiveRate::jaumann ? "jaumann" : "green-naghdi";
}
std::string to_string(StiffnessModel m) {
  return m == StiffnessModel::isotropic ? "isotropic" : "fabric";
}
ObjectiveRate objective_rate_from_string(const std::string& s) {
  if (s == "jaumann")
    return ObjectiveRate::jaumann;
  if (s == "green-naghdi")
    return ObjectiveRate::green_naghdi;
  throw InputError("Integration/Objective rate", s, "jaumann or green-naghdi");
}
StiffnessModel stiffness_model_from_string(const std::string& s) {
  if (s == "isotropic")
    return StiffnessModel::isotropic;
  if (s == "fabric")
    return StiffnessModel::fabric;
  throw InputError("Loading/Stiffness model", s, "isotropic or fabric");
}

// ------------------------------------------------------------------------------------ Fabric

Mat6 Fabric::nnnn_mandel() const {
  auto value = [&](int i, int j, int k, int l) {
    int count[3] = {0, 0, 0};
    ++count[i], ++count[j], ++count[k], ++count[l];
    for (int m = 0; m < 15; ++m) {
      int want[3] = {0, 0, 0};
      for (int q = 0; q < 4; ++q)
        ++want[nnnn_order[m][q] - 'x'];
      if (want[0] == count[0] && want[1] == count[1] && want[2] == count[2])
        return nnnn[m];
    }
    return 0.0; // not reached: the 15 multisets cover every index tuple
  };
  Mat6 n;
  for (int I = 0; I < 6; ++I)
    for (int J = 0; J < 6; ++J)
      n(I, J) =
          weights(I, J) * value(mandel::row[I], mandel::col[I], mandel::row[J], mandel::col[J]);
  return n;
}

// -------------------------------------------------------------------------------- Parameters

double Parameters::formation_rate(double gd) const {
  const double q = formation_quasistatic_rate;
  if (gd < q) // the quasi-static limit: a constant rate per unit strain (3.4)
    return formation_rest + formation_coefficient * std::pow(q, formation_exponent) * (gd / q);
  return formation_rest + formation_coefficient * std::pow(gd, formation_exponent);
}

double Parameters::formation_rate_derivative(double gd) const {
  const double q = formation_quasistatic_rate;
  if (gd < q)
    return formation_coefficient * std::pow(q, formation_exponent - 1.0);
  return formation_coefficient * formation_exponent *
         (gd > 0.0 ? std::pow(gd, formation_exponent - 1.0) : 0.0);
}

double Parameters::stiffness_weight(double gd) const {
  if (!rate_dependent_stiffness() || gd <= stiffness_rate_slow)
    return 0.0;
  if (gd >= stiffness_rate_fast)
    return 1.0;
  return std::log(gd / stiffness_rate_slow) / std::log(stiffness_rate_fast / stiffness_rate_slow);
}

double Parameters::stiffness_weight_derivative(double gd) const {
  if (!rate_dependent_stiffness() || gd <= stiffness_rate_slow || gd >= stiffness_rate_fast)
    return 0.0;
  return 1.0 / (gd * std::log(stiffness_rate_fast / stiffness_rate_slow));
}

void Parameters::validate() const {
  const std::size_t K = bins();
  require(K <= max_bins, "Age partition/Edges", std::to_string(K) + " bins",
          "at most " + std::to_string(max_bins) + " bins");
  require(long_bins < K, "Age partition/Long age bins", std::to_string(long_bins),
          "at most " + std::to_string(K - 1) + " (the first bin, from age 0, is short)");
  const std::size_t ns = short_bins();
  const std::string nshort = std::to_string(ns) + " short bins";
  require(population_rate.size() == ns && finite_nonnegative(population_rate),
          "Breakage/Population rates", join(population_rate),
          "one finite rate >= 0 per short bin (" + nshort + ")");
  require(stress_rate.size() == ns && finite_nonnegative(stress_rate), "Breakage/Stress rates",
          join(stress_rate), "one finite rate >= 0 per short bin (" + nshort + ")");
  auto finite = [](const std::vector<double>& v) {
    return std::all_of(v.begin(), v.end(), [](double x) { return std::isfinite(x); });
  };
  require(population_rate_slope.empty() ||
              (population_rate_slope.size() == ns && finite(population_rate_slope)),
          "Breakage/Population rate slopes", join(population_rate_slope),
          "empty (rate-independent) or one finite slope per short bin (" + nshort + ")");
  require(stress_rate_slope.empty() ||
              (stress_rate_slope.size() == ns && finite(stress_rate_slope)),
          "Breakage/Stress rate slopes", join(stress_rate_slope),
          "empty (rate-independent) or one finite slope per short bin (" + nshort + ")");
  require(std::isfinite(slope_limit_rate) && slope_limit_rate >= 0.0, "Breakage/Slope limit rate",
          show(slope_limit_rate), "a finite shear rate >= 0 (0: no limit)");
  require(std::isfinite(c_s) && c_s > 0.0, "Breakage/Long-age Weissenberg number", show(c_s),
          "a finite number > 0 (Eq. 23)");
  require(std::isfinite(c_S) && c_S >= 0.0, "Breakage/Long-age stress Weissenberg number",
          show(c_S), "'c_s' or a finite number > 0 (tau_S gamma_dot_eq = c_S in the long bins)");
  require(std::isfinite(shear_rate_min) && shear_rate_min >= 0.0, "Breakage/Minimum shear rate",
          show(shear_rate_min), "a finite number >= 0");
  require(std::isfinite(c_p) && c_p >= 0.0, "Breakage/Perturbation population coefficient",
          show(c_p), "a finite number >= 0 (Eq. 24)");
  require(std::isfinite(c_f) && c_l() >= 0.0, "Breakage/Perturbation force coefficient", show(c_f),
          "finite, at most the population coefficient c_p (c_l = c_p - c_f >= 0)");
  require(stiffness_scale.size() == K && finite_nonnegative(stiffness_scale),
          "Loading/Stiffness scales", join(stiffness_scale),
          "one finite scale >= 0 per bin (" + std::to_string(K) + " bins)");
  require(stiffness_scale_fast.empty() ||
              (stiffness_scale_fast.size() == K && finite_nonnegative(stiffness_scale_fast)),
          "Loading/Stiffness scales fast", join(stiffness_scale_fast),
          "empty (rate-independent) or one finite scale >= 0 per bin (" + std::to_string(K) +
              " bins)");
  if (!stiffness_scale_fast.empty())
    require(std::isfinite(stiffness_rate_fast) && stiffness_rate_slow > 0.0 &&
                stiffness_rate_fast > stiffness_rate_slow,
            "Loading/Stiffness node rates",
            join(std::vector<double>{stiffness_rate_slow, stiffness_rate_fast}),
            "two finite shear rates 0 < slow < fast (with Stiffness scales fast)");
  require(std::isfinite(stiffness_strain_rate) && stiffness_strain_rate >= 0.0 &&
              !(stiffness_strain_rate > 0.0 && !stiffness_scale_fast.empty()),
          "Loading/Stiffness strain rate", show(stiffness_strain_rate),
          "a finite shear rate >= 0 (0: stiffness by age), and 0 with Stiffness scales fast");
  require(unloading_per_strain.empty() ||
              (unloading_per_strain.size() == K && finite_nonnegative(unloading_per_strain) &&
               stiffness_strain_rate > 0.0),
          "Breakage/Unloading per strain", join(unloading_per_strain),
          "empty (none) or one finite U_j >= 0 per bin (" + std::to_string(K) +
              " bins), with Stiffness strain rate > 0");
  require(pressure_rate.empty() || (pressure_rate.size() == K && finite_nonnegative(pressure_rate)),
          "Loading/Collisional pressure rates", join(pressure_rate),
          "empty (none) or one finite rate >= 0 per bin (" + std::to_string(K) + " bins)");
  require(std::isfinite(tangential_ratio) && tangential_ratio >= 0.0,
          "Loading/Tangential stiffness ratio", show(tangential_ratio), "a finite number >= 0");
  require(std::isfinite(viscosity) && viscosity >= 0.0, "Loading/Contact viscosity",
          show(viscosity), "a finite number >= 0 (0: no contact dashpots)");
  if (stiffness == StiffnessModel::fabric) {
    require(fabric.size() == K, "Loading/Fabric nn", std::to_string(fabric.size()) + " bins",
            "one fabric per bin (" + std::to_string(K) + " bins)");
    for (std::size_t k = 0; k < K; ++k) {
      const Mat3& a = fabric[k].nn;
      const bool ok = a.allFinite() && (a - a.transpose()).norm() < 1e-12 &&
                      std::abs(a.trace() - 1.0) < 1e-6 && -max_eigenvalue(-a) > -1e-9;
      require(ok, "Loading/Fabric nn", "bin " + std::to_string(k),
              "symmetric, positive semidefinite, trace 1");
      const Mat6 N4 = fabric[k].nnnn_mandel();
      const Mat3 contracted = mandel::mat(N4 * mandel::vec(Mat3::Identity()));
      require(N4.allFinite() && (contracted - a).norm() < 1e-6, "Loading/Fabric nnnn",
              "bin " + std::to_string(k), "its contraction <n n n n>:I must equal <n n>");
    }
  }
  require(std::isfinite(formation_rest) && formation_rest >= 0.0, "Formation/Rate at rest",
          show(formation_rest), "a finite number >= 0");
  require(std::isfinite(formation_coefficient) && formation_coefficient >= 0.0,
          "Formation/Rate coefficient", show(formation_coefficient), "a finite number >= 0");
  require(std::isfinite(formation_exponent) && formation_exponent > 0.0, "Formation/Rate exponent",
          show(formation_exponent), "a finite number > 0");
  require(std::isfinite(formation_quasistatic_rate) && formation_quasistatic_rate >= 0.0,
          "Formation/Quasi-static rate", show(formation_quasistatic_rate),
          "a finite shear rate >= 0 (0: the power law at every rate)");
  const Mat3& s = onset_stress;
  require(s.allFinite() && (s - s.transpose()).norm() <= 1e-14 * (1.0 + s.norm()) &&
              max_eigenvalue(s) <= 1e-12 * s.norm(),
          "Formation/Onset stress", "tensor", "symmetric and compressive (no positive eigenvalue)");
  require(max_cohorts >= 2, "Integration/Maximum cohorts", std::to_string(max_cohorts),
          "an integer >= 2");
}

Parameters Parameters::example() {
  Parameters p;
  p.partition = AgePartition::standard();
  p.long_bins = 9;
  // Binary collisions (Fig. 1): contacts younger than ~1e-3 rarely break, most break near the
  // collision time 5e-3, the survivors more and more slowly. Illustrative values.
  p.population_rate = {0.0, 80.0, 150.0, 40.0, 8.0, 2.0, 0.5};
  p.stress_rate = {0.0, 80.0, 150.0, 40.0, 8.0, 2.0, 0.5};
  p.c_s = 2.0;
  p.shear_rate_min = 1e-6;
  p.c_p = 0.02;
  p.c_f = 0.01;
  p.stiffness = StiffnessModel::isotropic;
  p.stiffness_scale.assign(p.bins(), 1.0);
  p.tangential_ratio = 0.5;
  p.fabric.assign(p.bins(), Fabric{});
  p.formation_rest = 0.0;
  p.formation_coefficient = 10.0;
  p.formation_exponent = 1.0;
  p.onset_stress = -0.01 * Mat3::Identity();
  return p;
}

bool Parameters::operator==(const Parameters& o) const {
  return partition == o.partition && long_bins == o.long_bins &&
         population_rate == o.population_rate && stress_rate == o.stress_rate &&
         population_rate_slope == o.population_rate_slope &&
         stress_rate_slope == o.stress_rate_slope && slope_limit_rate == o.slope_limit_rate &&
         c_s == o.c_s && c_S == o.c_S && shear_rate_min == o.shear_rate_min && c_p == o.c_p &&
         c_f == o.c_f && stiffness == o.stiffness && stiffness_scale == o.stiffness_scale &&
         stiffness_scale_fast == o.stiffness_scale_fast &&
         stiffness_rate_slow == o.stiffness_rate_slow &&
         stiffness_rate_fast == o.stiffness_rate_fast &&
         stiffness_strain_rate == o.stiffness_strain_rate &&
         unloading_per_strain == o.unloading_per_strain && tangential_ratio == o.tangential_ratio &&
         pressure_rate == o.pressure_rate && viscosity == o.viscosity && fabric == o.fabric &&
         formation_rest == o.formation_rest && formation_coefficient == o.formation_coefficient &&
         formation_exponent == o.formation_exponent &&
         formation_quasistatic_rate == o.formation_quasistatic_rate &&
         onset_stress == o.onset_stress && objective_rate == o.objective_rate &&
         tension_clamp == o.tension_clamp && cut_at_edges == o.cut_at_edges &&
         max_cohorts == o.max_cohorts;
}

// ------------------------------------------------------------------------------ kinematics

double equivalent_shear_rate(const Mat3& D, double shear_rate_min) {
  return std::sqrt(2.0 * D.squaredNorm() + shear_rate_min * shear_rate_min);
}

Mat3 expm(const Mat3& A) {
  const double norm = A.lpNorm<Eigen::Infinity>();
  int squarings = 0;
  if (norm > 0.5)
    squarings = static_cast<int>(std::ceil(std::log2(norm / 0.5)));
  const Mat3 B = A / std::ldexp(1.0, squarings);
  Mat3 term = Mat3::Identity(), sum = Mat3::Identity();
  for (int k = 1; k <= 14; ++k) { // ||B|| <= 0.5: the remainder is below 0.5^15/15! ~ 2e-17
    term = term * B / k;
    sum += term;
  }
  for (int s = 0; s < squarings; ++s)
    sum = sum * sum;
  return sum;
}

Mat3 spin_rotation(const Mat3& W, double h) {
  const Vec3 w(W(2, 1), W(0, 2), W(1, 0)); // W x = w x x
  const double rate = w.norm();
  if (rate == 0.0 || h == 0.0)
    return Mat3::Identity();
  return rotation(w / rate, rate * h);
}

Mat3 polar_rotation(const Mat3& F) {
  Eigen::JacobiSVD<Mat3> svd(F, Eigen::ComputeFullU | Eigen::ComputeFullV);
  return svd.matrixU() * svd.matrixV().transpose();
}

namespace {

bool negative_semidefinite(const Mat3& S) {
  // -S positive semidefinite <=> all principal minors of -S are >= 0.
  const Mat3 m = -S;
  return m(0, 0) >= 0.0 && m(1, 1) >= 0.0 && m(2, 2) >= 0.0 &&
         m(0, 0) * m(1, 1) >= m(0, 1) * m(0, 1) && m(0, 0) * m(2, 2) >= m(0, 2) * m(0, 2) &&
         m(1, 1) * m(2, 2) >= m(1, 2) * m(1, 2) && m.determinant() >= 0.0;
}

/// Eigenvalues l0 <= l1 <= l2 of a symmetric S in closed form (Smith 1961).
Vec3 eigenvalues(const Mat3& S) {
  const double q = S.trace() / 3.0;
  const double off = S(0, 1) * S(0, 1) + S(0, 2) * S(0, 2) + S(1, 2) * S(1, 2);
  const double p2 = (S(0, 0) - q) * (S(0, 0) - q) + (S(1, 1) - q) * (S(1, 1) - q) +
                    (S(2, 2) - q) * (S(2, 2) - q) + 2.0 * off;
  if (p2 == 0.0)
    return Vec3::Constant(q);
  const double p = std::sqrt(p2 / 6.0);
  const double r = std::clamp(((S - q * Mat3::Identity()) / p).determinant() / 2.0, -1.0, 1.0);
  const double phi = std::acos(r) / 3.0;
  const double hi = q + 2.0 * p * std::cos(phi);
  const double lo = q + 2.0 * p * std::cos(phi + 2.0943951023931954923);
  return Vec3(lo, 3.0 * q - lo - hi, hi);
}

/// Unit eigenvector of S for the simple eigenvalue l: the largest cross product of two rows of
/// S - l I. False when it is ill-conditioned (l nearly double).
bool eigenvector(const Mat3& S, double l, Vec3& u) {
  const Mat3 M = S - l * Mat3::Identity();
  const Vec3 c0 = M.row(0).cross(M.row(1)), c1 = M.row(0).cross(M.row(2)),
             c2 = M.row(1).cross(M.row(2));
  const double n0 = c0.squaredNorm(), n1 = c1.squaredNorm(), n2 = c2.squaredNorm();
  const Vec3 v = n0 >= n1 && n0 >= n2 ? c0 : (n1 >= n2 ? c1 : c2);
  const double scale = M.squaredNorm();
  if (!(v.squaredNorm() > 1e-12 * scale * scale))
    return false;
  u = v.normalized();
  return true;
}

/// The projection without a full eigensolver: with one positive eigenvalue remove its part,
/// with two keep only the negative one's part (both use the well-separated eigenvalue).
bool project_closed_form(Mat3& S) {
  const Vec3 l = eigenvalues(S);
  Vec3 u;
  if (l(2) <= 0.0)
    return true;
  if (l(0) > 0.0) {
    S.setZero();
    return true;
  }
  if (l(1) <= 0.0) {
    if (!eigenvector(S, l(2), u))
      return false;
    S -= l(2) * u * u.transpose();
    return true;
  }
  if (!eigenvector(S, l(0), u))
    return false;
  S = l(0) * u * u.transpose();
  return true;
}

} // namespace

bool project_compressive(Mat3& S, Mat6* dP) {
  if (negative_semidefinite(S)) {
    if (dP)
      dP->setIdentity();
    return false;
  }
  if (!dP && project_closed_form(S))
    return true;
  Eigen::SelfAdjointEigenSolver<Mat3> eig;
  eig.computeDirect(S);
  const Vec3 lambda = eig.eigenvalues();
  const Mat3 V = eig.eigenvectors();
  const Vec3 clamped = lambda.cwiseMin(0.0);
  S = V * clamped.asDiagonal() * V.transpose();
  if (dP) {
    // Derivative of the matrix function f(l) = min(l, 0): V (Theta o (V^T dS V)) V^T.
    Mat3 theta;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) {
        const double gap = lambda(i) - lambda(j);
        theta(i, j) = std::abs(gap) > 1e-14 * (1.0 + std::abs(lambda(i)))
                          ? (clamped(i) - clamped(j)) / gap
                          : (lambda(i) < 0.0 ? 1.0 : 0.0);
      }
    *dP = mandel::matrix_of([&](const Mat3& x) {
      const Mat3 local = V.transpose() * x * V;
      return Mat3(V * theta.cwiseProduct(local) * V.transpose());
    });
  }
  return true;
}

// ------------------------------------------------------------------------------------- Law

Law::Law(Parameters p) : p_(std::move(p)) {
  p_.validate();
  stiffness_.resize(p_.bins());
  for (std::size_t k = 0; k < p_.bins(); ++k) {
    upper_.push_back(p_.partition.upper(k));
    pressure_.push_back(p_.pressure_rate_of(k));
    any_pressure_ = any_pressure_ || pressure_.back() > 0.0;
  }
  viscous_.resize(p_.bins());
  any_viscosity_ = p_.viscosity > 0.0;
  for (std::size_t k = 0; k < p_.bins(); ++k) {
    const double g = p_.stiffness_scale[k];
    Mat6 unit;
    if (p_.stiffness == StiffnessModel::isotropic) {
      unit = 2.0 * Mat6::Identity();
    } else {
      // Affine estimate for normal (k_n) and tangential (k_t = alpha k_n) springs:
      // d<f r>/dt = g [ N4:D + alpha ( sym(D A) - N4:D ) ] (docs/theory.md, "Loading").
      const Mat3 A = p_.fabric[k].nn;
      const Mat6 sym_DA =
          mandel::matrix_of([&](const Mat3& x) { return Mat3(0.5 * (x * A + A * x)); });
      const Mat6 N4 = p_.fabric[k].nnnn_mandel();
      unit = N4 + p_.tangential_ratio * (sym_DA - N4);
    }
    stiffness_[k] = g * unit;
    if (p_.rate_dependent_stiffness()) // the fast node's minus the slow node's (3.3b)
      stiffness_difference_.push_back((p_.stiffness_scale_fast[k] - g) * unit);
    // The dashpots of a contact act on the same relative velocity as its springs (3.3a).
    viscous_[k] = p_.viscosity * unit;
  }
}

State Law::initial_state() const {
  State s;
  s.cohorts.reserve(p_.max_cohorts + 1 + (p_.cut_at_edges ? p_.bins() : 0)); // + cut parts
  return s;
}

void Law::add_cohort(State& s, double n, double age, const Mat3& spatial_stress) const {
  Cohort c;
  c.n = n;
  c.age = c.age_lo = c.age_hi = age;
  c.strain = c.strain_lo = c.strain_hi = age * p_.stiffness_strain_rate;
  c.R = s.flow_frame;
  c.S = c.R.transpose() * sym(spatial_stress) * c.R;
  auto at = std::find_if(s.cohorts.begin(), s.cohorts.end(),
                         [&](const Cohort& o) { return o.age < age; });
  s.cohorts.insert(at, c);
}

Law::RateIntegrals Law::integrate_rates(double a0, double a1, double gd, bool perturbed) const {
  return integrate_rates(a0, a1, gd, perturbed, bin_of(a0));
}

Law::RateIntegrals Law::integrate_rates(double a0, double a1, double gd, bool perturbed,
                                        std::size_t first) const {
  // Short bins: piecewise constant in age (the measured table). Long ages: gd/c_s (Eq. 23)
  // for the population, gd/c_S for the stress (c_S = c_s unless set) plus, when perturbed, c_p/a
  // for the population (Eq. 24) and c_l/a = (c_p - c_f)/a for the stress (Eqs. 24-25), integrated
  // exactly: int c/a da = c ln(a1/a0).
  RateIntegrals r;
  const std::size_t ns = p_.short_bins();
  double a = a0;
  for (std::size_t k = first; a < a1 && k < ns; ++k) {
    const double hi = std::min(a1, upper_[k]);
    r.population += p_.population_rate_at(k, gd) * (hi - a);
    r.stress += p_.stress_rate_at(k, gd) * (hi - a);
    r.d_population += p_.population_rate_slope_at(k, gd) * (hi - a);
    r.d_stress += p_.stress_rate_slope_at(k, gd) * (hi - a);
    a = hi;
  }
  if (a < a1) {
    const double length = a1 - a;
    r.population += gd / p_.c_s * length;
    r.stress += gd / p_.c_S_value() * length;
    r.d_population += length / p_.c_s;
    r.d_stress += length / p_.c_S_value();
    if (perturbed) {
      const double log_ratio = log1p_small(length / a);
      r.population += p_.c_p * log_ratio;
      r.stress += p_.c_l() * log_ratio;
    }
  }
  return r;
}

const Mat6& Law::mean_stiffness(const Mat6* G, double a0, double a1, std::size_t first,
                                Mat6& scratch) const {
  scratch.setZero();
  for (std::size_t k = first; k < p_.bins() && p_.partition.lower(k) < a1; ++k) {
    const double lo = std::max(a0, p_.partition.lower(k)), hi = std::min(a1, p_.partition.upper(k));
    scratch += (hi - lo) / (a1 - a0) * G[k];
  }
  return scratch;
}

const Mat6& Law::newborn_stiffness(const Mat6* G, double dt, Mat6& scratch) const {
  // Contacts born uniformly in the step reach ages u in [0, dt]; their loading is
  // int_0^u G(a) da D, on average (1/dt) int_0^dt G(a) (dt - a) da D = (dt/2) G_new : D.
  if (dt <= p_.partition.upper(0))
    return G[0];
  scratch.setZero();
  for (std::size_t k = 0; k < p_.bins() && p_.partition.lower(k) < dt; ++k) {
    const double lo = p_.partition.lower(k), hi = std::min(dt, p_.partition.upper(k));
    scratch += ((dt - lo) * (dt - lo) - (dt - hi) * (dt - hi)) / (dt * dt) * G[k];
  }
  return scratch;
}

double Law::mean_pressure_rate(double a0, double a1, std::size_t first) const {
  double q = 0.0;
  for (std::size_t k = first; k < p_.bins() && p_.partition.lower(k) < a1; ++k) {
    const double lo = std::max(a0, p_.partition.lower(k)), hi = std::min(a1, p_.partition.upper(k));
    q += (hi - lo) / (a1 - a0) * pressure_[k];
  }
  return q;
}

double Law::newborn_pressure_rate(double dt) const {
  if (dt <= p_.partition.upper(0))
    return pressure_[0];
  double q = 0.0;
  for (std::size_t k = 0; k < p_.bins() && p_.partition.lower(k) < dt; ++k) {
    const double lo = p_.partition.lower(k), hi = std::min(dt, p_.partition.upper(k));
    q += ((dt - lo) * (dt - lo) - (dt - hi) * (dt - hi)) / (dt * dt) * pressure_[k];
  }
  return q;
}

double Law::strain_unloading(double s0, double s1, double* U_end) const {
  const std::vector<double>& U = p_.unloading_per_strain;
  double sum = 0.0;
  std::size_t j = bin_of(s0);
  for (double s = s0; s < s1; ++j) {
    const double hi = std::min(s1, upper_[j]);
    sum += U[j] * (hi - s);
    s = hi;
    if (hi >= s1)
      break;
  }
  *U_end = U[std::min(j, U.size() - 1)];
  return p_.stiffness_strain_rate * sum;
}

bool Law::rates_age_independent(std::size_t bin, bool perturbed) const {
  return bin < p_.short_bins() || !perturbed || (p_.c_p == 0.0 && p_.c_f == 0.0);
}

void Law::step(State& s, const Mat3& L, double dt, bool perturbed, Mat6* tangent) const {
  const Mat3 D = sym(L);
  const double gd = equivalent_shear_rate(D, p_.shear_rate_min);
  const Vec6 dgd_dD = gd > 0.0 ? Vec6(2.0 * mandel::vec(D) / gd) : Vec6::Zero();
  if (tangent)
    tangent->setZero();
  // Rate-dependent stiffness (3.3b): the per-bin stiffness at this step's gamma_dot_eq,
  // G_k = G_slow,k + w (G_fast,k - G_slow,k), and dG_k/dgd = (dw/dgd) (G_fast,k - G_slow,k).
  const bool rate_stiffness = p_.rate_dependent_stiffness();
  const double w_fast = p_.stiffness_weight(gd), dw_dgd = p_.stiffness_weight_derivative(gd);
  // On the stack (no heap allocation per step, 7a); uninitialized unless rate-dependent.
  std::array<Mat6, max_bins> stiffness_now;
  if (rate_stiffness)
    for (std::size_t k = 0; k < p_.bins(); ++k)
      stiffness_now[k] = stiffness_[k] + w_fast * stiffness_difference_[k];
  const Mat6* Gk = rate_stiffness ? stiffness_now.data() : stiffness_.data();
  const bool stiffness_tangent = rate_stiffness && dw_dgd != 0.0;
  // Strain-age stiffness (3.3c): a cohort's stiffness bin is that of its stiffness age
  // e/gamma_r, which advances by ds = gamma_dot_eq dt/gamma_r in the step (dt without).
  const bool strain_age = p_.strain_age_stiffness();
  const double ds = strain_age ? gd * dt / p_.stiffness_strain_rate : dt;
  const double dds_dgd = strain_age ? dt / p_.stiffness_strain_rate : 0.0;
  const bool unloads_in_strain = p_.strain_unloading();

  // Incremental rotations of the two half steps (Strang splitting: turn, load and relax, turn).
  Mat3 Q1, Q2;
  if (p_.objective_rate == ObjectiveRate::jaumann) {
    Q1 = Q2 = spin_rotation(skew(L), 0.5 * dt); // Eqs. 19-22: Q = exp(W dt/2)
  } else {
    const Mat3 half = expm(0.5 * dt * L);
    const Mat3 F_mid = half * s.F, F_end = half * F_mid;
    const Mat3 R0 = polar_rotation(s.F), R_mid = polar_rotation(F_mid);
    const Mat3 R_end = polar_rotation(F_end);
    Q1 = R_mid * R0.transpose();
    Q2 = R_end * R_mid.transpose();
    s.F = F_end;
  }

  // Relaxation factors of one step at integrated rates (l_g, l_S). Exact for constant rates:
  // S' = -r_S S + n0 e^{-r_g t} Pi gives S1 = e^{-l_S} S0 + n0 dt psi Pi, psi = e^{-l_S}
  // phi(l_g - l_S) = (e^{-l_S} - e^{-l_g})/(l_g - l_S), evaluated as e^{-l_g} phi(l_S - l_g)
  // when l_S > l_g (fast unloading: e^{-l_S} phi(l_g - l_S) would be 0 * inf). Cohorts that
  // stay inside a bin with age-independent rates share them. No default member initializers:
  // the per-bin array is not cleared every step, only the ready flags are.
  struct Factors {
    double decay, survive, psi, dpsi_dS, dpsi_dg, d_stress, d_population;
  };
  auto factors_of = [&](const RateIntegrals& r) {
    Factors f;
    f.d_stress = r.d_stress;
    f.d_population = r.d_population;
    f.decay = exp_neg(r.stress);
    f.survive = exp_neg(r.population);
    const double x = r.population - r.stress;
    const bool direct = x >= 0.0;
    const double e = direct ? f.decay : f.survive, y = direct ? x : -x, ph = phi(y);
    f.psi = e * ph;
    if (tangent) { // d psi / d l_S and d psi / d l_g
      const double d = dphi(y);
      const double own = -e * (ph + d), other = e * d;
      f.dpsi_dS = direct ? own : other;
      f.dpsi_dg = direct ? other : own;
    }
    return f;
  };
  std::array<Factors, max_bins> shared;
  std::array<bool, max_bins> ready{};
  // With the unloading per strain (3.3d): the factors of the last (age bin, stiffness bin) pair.
  Factors last_factors;
  std::size_t last_k = max_bins, last_j = max_bins;

  // R_mid^T D R_mid = R^T (Q1^T D Q1) R and R_{n+1} = (Q2 Q1) R: two products per step instead
  // of two per cohort.
  const Mat3 D1 = Q1.transpose() * D * Q1, QQ = Q2 * Q1;
  Mat6 dP, scratch;
  // The viscous stress of this step (not history): per cohort n eta R_{n+1} (E_k : R_mid^T D
  // R_mid) R_{n+1}^T — the stretching seen in the mid-step frame, like the springs' loading, so
  // that a superposed rotation turns it exactly — and its tangent n eta M(R_{n+1}) E_k
  // M(R_mid)^T + (dn/dgd) vec(...) (x) dgd/dD.
  std::array<double, 6> viscous{};
  // R_mid = Q_mid R0: Q_mid = Q1 for the old cohorts (R0 their start-of-step frame), the
  // identity for the newborn (R0 its mid-step frame); formed only for the tangent.
  auto viscous_tangent = [&](const Cohort& c, const Mat6& E, const Vec6& local, double dn_dgd,
                             const Mat3& Q_mid, const Mat3& R0) {
    const Mat6 M = mandel::rotation(c.R);
    *tangent += c.n * M * E * mandel::rotation(Mat3(Q_mid * R0)).transpose();
    if (dn_dgd != 0.0)
      *tangent += (dn_dgd * M * local) * dgd_dD.transpose();
  };
  if (p_.cut_at_edges)
    cut_at_edges(s, dt, gd, perturbed);
  for (Cohort& c : s.cohorts) {
    const std::size_t k = bin_of(c.age);
    const bool inside = c.age + dt <= upper_[k];
    // The stiffness age at the step's start (the age without 3.3c).
    const double s0 = strain_age ? c.strain / p_.stiffness_strain_rate : c.age;
    // The stiffness bin j and whether the step stays inside it (the age bin without 3.3c).
    const std::size_t j = strain_age ? bin_of(s0) : k;
    const bool inside_s = strain_age ? s0 + ds <= upper_[j] : inside;
    Factors local;
    const Factors* f = &local;
    const bool shareable = inside && rates_age_independent(k, perturbed);
    if (shareable && !unloads_in_strain) {
      if (!ready[k]) {
        shared[k] = factors_of(integrate_rates(c.age, c.age + dt, gd, perturbed, k));
        ready[k] = true;
      }
      f = &shared[k];
    } else {
      // 3.3d inside one stiffness bin j as well: the step's unloading is gamma_r U_j ds for
      // every such cohort, so the factors depend on (k, j) only. Cohorts come in age order, so
      // neighbours share the pair: the last one is kept.
      const bool by_pair = shareable && inside_s;
      if (!by_pair || k != last_k || j != last_j) {
        RateIntegrals r = integrate_rates(c.age, c.age + dt, gd, perturbed, k);
        if (unloads_in_strain) { // 3.3d: + gamma_r int U ds over the stiffness ages of the step
          double U_end = 0.0;
          r.stress += strain_unloading(s0, s0 + ds, &U_end);
          r.d_stress += U_end * dt;
        }
        local = factors_of(r);
        if (by_pair) {
          last_factors = local;
          last_k = k;
          last_j = j;
        }
      }
      if (by_pair)
        f = &last_factors;
    }
    const Mat6& G = inside_s ? Gk[j] : mean_stiffness(Gk, s0, s0 + ds, j, scratch);
    // Pi / n = G : D - q gamma_dot_eq I in the cohort frame (I is frame-independent)
    const Vec6 stretching = local_stretching(c.R, D1);
    Vec6 load = G * stretching;
    // The dashpots' E_k : stretching in the end-of-step bin kv (3.3a): inside one bin with g_k > 0
    // it is (eta / g_k) G : stretching, already computed for the springs.
    Vec6 viscous_local;
    std::size_t kv = k;
    if (any_viscosity_) {
      kv = inside_s && s0 + ds < upper_[j] ? j : bin_of(s0 + ds);
      const double g = p_.stiffness_scale_with_weight(j, w_fast);
      viscous_local = inside_s && kv == j && g > 0.0 ? Vec6((p_.viscosity / g) * load)
                                                     : Vec6(viscous_[kv] * stretching);
    }
    const double q =
        !any_pressure_ ? 0.0 : (inside ? pressure_[k] : mean_pressure_rate(c.age, c.age + dt, k));
    if (q > 0.0)
      load.head<3>().array() -= q * gd;
    const Mat3 S0 = c.S;
    const double n0 = c.n;
    c.S = f->decay * S0 + (n0 * dt * f->psi) * mandel::mat(load);
    // Every contact decays alike and is loaded in proportion to its population, which has no
    // first moment about the mean age: the stress moment only decays. Kept only for the cuts.
    if (p_.cut_at_edges)
      c.T *= f->decay;
    c.n *= f->survive;
    const Mat3 R0 = c.R;
    c.R = QQ * R0;
    c.age += dt;
    c.age_lo += dt;
    c.age_hi += dt;
    c.strain += gd * dt;
    c.strain_lo += gd * dt;
    c.strain_hi += gd * dt;
    const bool clamp = p_.tension_clamp;
    if (clamp)
      project_compressive(c.S, tangent ? &dP : nullptr);
    if (tangent) {
      Vec6 per_gd = -f->decay * f->d_stress * mandel::vec(S0) +
                    n0 * dt * (f->dpsi_dS * f->d_stress + f->dpsi_dg * f->d_population) * load;
      if (q > 0.0)
        per_gd.head<3>().array() -= n0 * dt * f->psi * q;
      if (stiffness_tangent) { // d load / dw: the same mean of G_fast - G_slow (3.3b)
        Mat6 scratch_difference;
        const double a0 = c.age - dt; // the start of the step's ages (c.age is its end now)
        const Mat6& dG = inside ? stiffness_difference_[k]
                                : mean_stiffness(stiffness_difference_.data(), a0, a0 + dt, k,
                                                 scratch_difference);
        per_gd += (n0 * dt * f->psi * dw_dgd) * (dG * stretching);
      }
      if (strain_age && !inside_s && ds > 0.0) {
        // d/d(ds) of the mean over [s0, s0 + ds] is (G(s0 + ds) - mean)/ds (3.3c)
        const Mat6 dG = (dds_dgd / ds) * (Gk[bin_of(s0 + ds)] - G);
        per_gd += (n0 * dt * f->psi) * (dG * stretching);
      }
      Mat6 dS = per_gd * dgd_dD.transpose() +
                (n0 * dt * f->psi) * G * mandel::rotation(Mat3(Q1 * R0).transpose());
      if (clamp)
        dS = dP * dS;
      *tangent += mandel::rotation(c.R) * dS;
    }
    if (any_viscosity_) // n eta E_k : D in the cohort's end-of-step frame (3.3a)
    {
      add_rotated(viscous, c.R, viscous_local, c.n);
      if (tangent)
        viscous_tangent(c, viscous_[kv], viscous_local, -c.n * f->d_population, Q1, R0);
    }
  }

  // The newborn cohort: contacts formed during the step (rate nu(gd)), represented at age
  // dt/2 with their onset (dashpot) stress and half a step of loading (Eq. 15's boundary term).
  const double nu = p_.formation_rate(gd);
  if (nu > 0.0) {
    RateIntegrals half = integrate_rates(0.0, 0.5 * dt, gd, perturbed);
    if (unloads_in_strain) { // its mean contact has the stiffness age ds/2 (3.3d)
      double U_end = 0.0;
      half.stress += strain_unloading(0.0, 0.5 * ds, &U_end);
      half.d_stress += U_end * 0.5 * dt;
    }
    const double survive = std::exp(-half.population);
    const double force_decay = std::exp(half.population - half.stress);
    Cohort c;
    c.n = nu * dt * survive;
    c.age = 0.5 * dt;
    c.age_lo = 0.0;
    c.age_hi = dt;
    c.strain = 0.5 * gd * dt;
    c.strain_lo = 0.0;
    c.strain_hi = gd * dt;
    const Mat3& frame = s.flow_frame; // at mid-step, like L
    // With 3.3c the same weighting in stiffness age: the contacts reach e/gamma_r in [0, ds].
    const Mat6& G = newborn_stiffness(Gk, ds, scratch);
    const Vec6 newborn_stretching = local_stretching(frame, D);
    Vec6 load = G * newborn_stretching;
    const double q = any_pressure_ ? newborn_pressure_rate(dt) : 0.0;
    if (q > 0.0)
      load.head<3>().array() -= q * gd;
    const Mat3 per_contact = force_decay * gd * p_.onset_stress + 0.5 * dt * mandel::mat(load);
    c.S = c.n * per_contact;
    c.R = Q2 * frame;
    if (p_.tension_clamp)
      project_compressive(c.S, tangent ? &dP : nullptr);
    if (tangent) {
      const double dnu = p_.formation_rate_derivative(gd);
      const double dn = dt * survive * (dnu - nu * half.d_population);
      Vec6 per_gd = dn * mandel::vec(per_contact) +
                    c.n * force_decay * (1.0 - gd * (half.d_stress - half.d_population)) *
                        mandel::vec(p_.onset_stress);
      if (q > 0.0)
        per_gd.head<3>().array() -= 0.5 * c.n * dt * q;
      if (stiffness_tangent) {
        Mat6 scratch_difference;
        per_gd += (0.5 * c.n * dt * dw_dgd) *
                  (newborn_stiffness(stiffness_difference_.data(), dt, scratch_difference) *
                   newborn_stretching);
      }
      if (strain_age && ds > p_.partition.upper(0)) {
        // N(ds) = (2/ds^2) int_0^ds G(s)(ds - s) ds: dN/d(ds) = (2/ds)(mean over [0, ds] - N)
        Mat6 scratch_mean;
        const Mat6 dG = (2.0 * dds_dgd / ds) * (mean_stiffness(Gk, 0.0, ds, 0, scratch_mean) - G);
        per_gd += (0.5 * c.n * dt) * (dG * newborn_stretching);
      }
      Mat6 dS =
          per_gd * dgd_dD.transpose() + (0.5 * c.n * dt) * G * mandel::rotation(frame.transpose());
      if (p_.tension_clamp)
        dS = dP * dS;
      *tangent += mandel::rotation(c.R) * dS;
    }
    if (any_viscosity_) {
      const double dnu = p_.formation_rate_derivative(gd);
      const Mat6& E = viscous_[bin_of(strain_age ? c.strain / p_.stiffness_strain_rate : c.age)];
      const Vec6 local = E * local_stretching(frame, D);
      add_rotated(viscous, c.R, local, c.n);
      if (tangent)
        viscous_tangent(c, E, local, dt * survive * (dnu - nu * half.d_population),
                        Mat3::Identity(), frame);
    }
    s.cohorts.push_back(c);
  }
  s.viscous << viscous[0], viscous[5], viscous[4], viscous[5], viscous[1], viscous[3], viscous[4],
      viscous[3], viscous[2];
  s.time += dt;
  merge(s, perturbed);
}

std::size_t Law::cut_points(const Cohort& c, double dt, bool perturbed, double* cuts) const {
  // Narrow cohorts (the newborn, the crossing parts) are stepped as one: their contacts are
  // within dt of the mean, whose crossing the step integrates exactly (mean_stiffness,
  // integrate_rates). The same relative tie as merge() keeps a cut off an end.
  const double lo = c.age_lo, hi = c.age_hi, tol = tie * std::max(hi, dt);
  if (!(hi - lo > dt + tol))
    return 0;
  // Only where the rates do not depend on age, where merge() makes cohorts wide: under the slow
  // rates of Eqs. 24-25 the long cohorts are not merged, so there none is cut either.
  const std::size_t first = bin_of(lo * (1.0 + tie));
  if (!rates_age_independent(first, perturbed))
    return 0;
  std::size_t n = 0;
  double found[2 * max_bins];
  for (std::size_t k = first; k + 1 < p_.bins() && upper_[k] < hi + dt; ++k)
    for (const double x : {upper_[k] - dt, upper_[k]})
      if (x - lo > tol && hi - x > tol)
        found[n++] = x;
  // Ascending (with dt above a bin's width, e_{k+1} - dt can fall below e_k), without repeats.
  std::sort(found, found + n);
  std::size_t m = 0;
  for (std::size_t i = 0; i < n; ++i)
    if (m == 0 || found[i] - found[m - 1] > tol)
      found[m++] = found[i];
  // At most max_cuts, the youngest (only a state made with another dt, or by add_cohort, can
  // need more; its oldest part then stays wide until a later step cuts it).
  m = std::min(m, max_cuts);
  for (std::size_t i = 0; i < m; ++i) // oldest first
    cuts[i] = found[m - 1 - i];
  return m;
}

void Law::cut_at_edges(State& s, double dt, double gd, bool perturbed) const {
  auto& c = s.cohorts;
  std::size_t extra = 0;
  double cuts[max_cuts];
  for (const Cohort& x : c)
    extra += cut_points(x, dt, perturbed, cuts);
  if (extra == 0)
    return;
  // In place from the youngest: cohort i's parts land at i + (the parts added before it) >= i,
  // so no cohort is overwritten before it is cut. Reserved once per state (no allocation in
  // steady use).
  const std::size_t old_size = c.size();
  if (c.capacity() < old_size + extra)
    c.reserve(old_size + extra + p_.bins());
  c.resize(old_size + extra);
  std::size_t out = old_size + extra;
  for (std::size_t i = old_size; i-- > 0;) {
    const Cohort x = c[i];
    const std::size_t m = cut_points(x, dt, perturbed, cuts);
    if (m == 0) {
      c[--out] = x;
      continue;
    }
    const double w = x.age_hi - x.age_lo;
    const double shape = exp_shape((x.age - x.age_lo) / w);
    // The stress per contact along the cohort: s(a) = A + B h(a), h(a) = (1 - e^{-kappa (a -
    // age)})/kappa, kappa = r_S - r_g of its bin at this step's rate. In a steady stream through
    // the bin every contact's s relaxes at kappa towards the same local equilibrium from the
    // same value at the bin's lower edge, so this form is exact there (and linear in age as
    // kappa -> 0). A and B from the cohort's S (mean) and T (first moment): S/n = A + B E[h],
    // T/n = B E[(a - age) h], E over the reconstructed density. For each part the same s(a)
    // gives S_j = n_j (A + B E_j[h]) and T_j about the part's mean, so the parts sum to S and T.
    // Expectations through M_j(kappa) = E_j[e^{-kappa (a - age_j)}], ln M_j = kappa (age_j -
    // lo_j) + ln zeta((x_j + kappa w_j)) - ln zeta(x_j), d ln M_j / d kappa = (age_j - lo_j) -
    // w_j exp_mean(x_j + kappa w_j). Where |kappa w| > 30 the profile is flat but for a layer
    // at the young end: B = 0 (each part its share of S, no moment). As kappa -> 0 the profile
    // is linear, B = T / (n Var(a)), Var(a) = -w^2 exp_mean'(x). (kappa leaves out the strain
    // unloading of 3.3d, which varies along the cohort.)
    const std::size_t k = bin_of(x.age_lo * (1.0 + tie));
    const double kappa = k < p_.short_bins()
                             ? p_.stress_rate_at(k, gd) - p_.population_rate_at(k, gd)
                             : gd / p_.c_S_value() - gd / p_.c_s;
    const bool flat = !(std::abs(kappa * w) <= 30.0);
    // E[e^{-kappa (a - m)}] over [lo, lo + wj] with shape xj and mean m_j, and its derivative
    // in kappa, as (value, d value / d kappa) about the parent's mean age `ref`.
    auto moments = [&](double lo, double wj, double xj, double mj, double ref) {
      const double kw = kappa * wj;
      const double lnM = kappa * (mj - lo) + log_zeta(xj + kw) - log_zeta(xj);
      const double M = std::exp(lnM - kappa * (mj - ref));
      const double dlnM = (mj - lo) - wj * exp_mean(xj + kw);
      return std::array<double, 2>{M, M * dlnM}; // E[e^{-kappa (a - ref)}], E relative to m_j
    };
    // In terms of the cohort's totals (no division by n: a population can decay to nothing
    // while its stress, unloading more slowly, does not): with fT = T / E[(a - age) h],
    // S_j = f_j (S + (E_j[h] - E[h]) fT) and T_j = f_j E_j[(a - age_j) h] fT.
    Mat3 fT = Mat3::Zero();
    double Eh = 0.0;
    const bool linear = std::abs(kappa * w) < 1e-6;
    if (!flat) {
      const double var = -w * w * exp_mean_derivative(shape);
      double Eah = var;
      if (!linear) {
        const auto m = moments(x.age_lo, w, shape, x.age, x.age);
        Eh = (1.0 - m[0]) / kappa;
        Eah = m[1] / kappa;
      }
      // A spread too small to carry a moment (all contacts at one end) takes none.
      if (Eah > 1e-12 * w * w)
        fT = x.T / Eah;
    }
    // Strain along the cohort's ages: linear from its youngest to its oldest contact, shifted
    // so that it is the cohort's mean strain at its mean age (the parts' ages average to it, so
    // their n-weighted mean strain is the cohort's).
    const double ds_da = (x.strain_hi - x.strain_lo) / w;
    const double shift = x.strain - (x.strain_lo + ds_da * (x.age - x.age_lo));
    auto strain_at = [&](double a) { return x.strain_lo + ds_da * (a - x.age_lo); };
    for (std::size_t j = m + 1; j-- > 0;) { // youngest part first, into the slots from the end
      const double lower = j < m ? cuts[j] : x.age_lo, upper = j > 0 ? cuts[j - 1] : x.age_hi;
      const double u0 = (lower - x.age_lo) / w, u1 = (upper - x.age_lo) / w;
      Cohort& q = c[--out];
      q = x;
      const double f = exp_fraction(shape, u0, u1);
      const double xj = shape * (u1 - u0), wj = upper - lower;
      q.n = f * x.n;
      q.age_lo = lower;
      q.age_hi = upper;
      q.age = lower + wj * exp_mean(xj);
      if (flat) {
        q.S = f * x.S;
        q.T.setZero();
      } else if (linear) { // h = a - age: E_j[h] = age_j - age, E_j[(a - age_j) h] = Var_j
        q.S = f * (x.S + (q.age - x.age) * fT);
        q.T = (-f * wj * wj * exp_mean_derivative(xj)) * fT;
      } else {
        // E_j[h] = (1 - E_j[e^{-kappa (a - age)}])/kappa; E_j[(a - age_j) h] = e^{-kappa (age_j -
        // age)} M_j'(kappa)/kappa.
        const auto mj = moments(lower, wj, xj, q.age, x.age);
        q.S = f * (x.S + ((1.0 - mj[0]) / kappa - Eh) * fT);
        q.T = (f * mj[1] / kappa) * fT;
      }
      q.strain_lo = strain_at(lower) + shift;
      q.strain_hi = strain_at(upper) + shift;
      q.strain = strain_at(q.age) + shift;
    }
  }
}

Mat6 Law::tangent(const State& s, const Mat3& L, double dt, bool perturbed) const {
  State trial = s;
  Mat6 t;
  step(trial, L, dt, perturbed, &t);
  return t;
}

void Law::merge(State& s, bool perturbed) const {
  const bool moments = p_.cut_at_edges; // the stress moment T is kept only for the cuts
  auto combine = [moments](Cohort& into, const Cohort& other) {
    const Mat3 S_into = into.spatial_stress(), S_other = other.spatial_stress();
    const Mat3 total = S_into + S_other;
    const double n = into.n + other.n;
    const double age =
        n > 0.0 ? (into.n * into.age + other.n * other.age) / n : 0.5 * (into.age + other.age);
    // The stress moments about the new mean age (parallel axes), spatial frame.
    Mat3 moment = Mat3::Zero();
    if (moments)
      moment = into.R * into.T * into.R.transpose() + (into.age - age) * S_into +
               other.R * other.T * other.R.transpose() + (other.age - age) * S_other;
    into.age = age;
    into.strain = n > 0.0 ? (into.n * into.strain + other.n * other.strain) / n
                          : 0.5 * (into.strain + other.strain);
    into.strain_lo = std::min(into.strain_lo, other.strain_lo);
    into.strain_hi = std::max(into.strain_hi, other.strain_hi);
    // The merged contacts are loaded in one frame: the rotation nearest the n-weighted mean of
    // the two (docs/theory.md 3.7), so that each cohort's contacts are off their own frame by
    // the other's share of the angle between them (taking the larger cohort's frame left the
    // smaller one's wholly off: an error first order in the cohort's width).
    into.R = mean_frame(into.R, into.n, other.R, other.n);
    into.n = n;
    into.age_lo = std::min(into.age_lo, other.age_lo);
    into.age_hi = std::max(into.age_hi, other.age_hi);
    into.S = into.R.transpose() * total * into.R;
    if (moments)
      into.T = into.R.transpose() * moment * into.R;
  };
  // Exact merges: adjacent cohorts wholly inside one bin whose rates do not depend on age,
  // born in the same slot of half the bin's width (by mean birth time), so that which cohorts
  // form a group does not depend on the step once the step divides the slots.
  //
  // Every decision is made with a relative tolerance tie = 1e-9 (docs/theory.md 3.7): when the
  // step divides the edges and slots, ages and birth times land exactly on them in exact
  // arithmetic and a time round-off of 1e-16 (another time unit, fem/law_units) would flip the
  // comparison. A value within tie of an edge or slot boundary is taken to be on it: an age
  // on an edge belongs to the upper bin, a cohort whose oldest contact is on the upper edge is
  // not inside the bin, a birth time on a slot boundary opens the next slot. So a relative
  // perturbation of the times below ~1e-10 cannot change a decision unless a value falls
  // within that perturbation of the tolerance band's edge.
  auto slot = [&](const Cohort& x, std::size_t k) {
    if (k + 1 == p_.bins())
      return 0.0;
    const double u = (s.time - x.age) / (0.5 * (p_.partition.upper(k) - p_.partition.lower(k)));
    const double r = std::round(u);
    return std::abs(u - r) <= tie * std::max(1.0, std::abs(u)) ? r : std::floor(u);
  };
  // With a strain-age stiffness (3.3c) an age bin can hold several stiffness bins: cohorts merge
  // only when all their contacts lie in one (the older's most strained contact inside the
  // stiffness bin of the younger's least strained one, the test of the age bins in strain), so
  // that no contact takes another bin's stiffness from the merged mean.
  const bool strain_age = p_.strain_age_stiffness();
  auto same_stiffness_bin = [&](const Cohort& older, const Cohort& younger) {
    if (!strain_age)
      return true;
    const double r = p_.stiffness_strain_rate;
    const std::size_t j = bin_of(younger.strain_lo / r * (1.0 + tie));
    return older.strain_hi / r < upper_[j] * (1.0 - tie);
  };
  auto& c = s.cohorts;
  // Under the slow rates of Eqs. 24-25 long-age cohorts never merge: skip their bin lookup.
  const bool slow = perturbed && !(p_.c_p == 0.0 && p_.c_f == 0.0);
  const double long_start = p_.long_bins > 0 ? p_.partition.lower(p_.short_bins())
                                             : std::numeric_limits<double>::infinity();
  std::size_t out = 0;
  for (std::size_t i = 0; i < c.size(); ++i) {
    if (out > 0 && !(slow && c[i].age_lo >= long_start * (1.0 - tie))) {
      Cohort& older = c[out - 1];
      const std::size_t k = bin_of(c[i].age_lo * (1.0 + tie));
      if (older.age_hi < upper_[k] * (1.0 - tie) && rates_age_independent(k, perturbed) &&
          slot(older, k) == slot(c[i], k) && same_stiffness_bin(older, c[i])) {
        combine(older, c[i]);
        continue;
      }
    }
    if (out != i)
      c[out] = c[i];
    ++out;
  }
  c.resize(out);
  // Over capacity (ages kept under perturbation): merge the neighbours closest in log age.
  while (c.size() > p_.max_cohorts) {
    std::size_t best = 0;
    double best_ratio = std::numeric_limits<double>::infinity();
    for (std::size_t i = 0; i + 1 < c.size(); ++i) {
      const double ratio = c[i].age / std::max(c[i + 1].age, 1e-300);
      if (ratio < best_ratio) {
        best_ratio = ratio;
        best = i;
      }
    }
    combine(c[best], c[best + 1]);
    c.erase(c.begin() + static_cast<std::ptrdiff_t>(best) + 1);
  }
}

Mat3 Law::stress(const State& s) const {
  Mat3 sigma = s.viscous;
  for (const Cohort& c : s.cohorts)
    sigma += c.spatial_stress();
  return sigma;
}

AgeTotals Law::totals(const State& s) const {
  AgeTotals t(p_.bins());
  for (const Cohort& c : s.cohorts)
    t.add(bin_of(c.age), c.n, c.spatial_stress());
  return t;
}

} // namespace enduring::law
