// The age-spectrum constitutive law (docs/theory.md): the stress of a material point is the sum
// of the stresses carried by Lagrangian age cohorts of contacts (seed paper Eq. 12), each loaded
// by the stretching through an age-dependent contact stiffness, relaxed by breakage at its own
// rates (Eqs. 13, 23-25) and turned with the material by an objective rate (Eqs. 19-22).
//
// Plain C++17 + Eigen (no deal.II): `enduring point` and the FEM quadrature points run this code.
// Conventions: L_ij = dv_i/dx_j, D = sym(L), W = skew(L); stress tension-positive
// (common/stress.hpp); the flow frame has x along the flow, y along the vorticity, z along the
// gradient (v_x = gamma_dot z).
#pragma once

#include "common/age_partition.hpp"
#include "common/tensor.hpp"
#include "coupling/mandel.hpp"

#include <algorithm>
#include <array>
#include <cstddef>
#include <string>
#include <vector>

namespace enduring::law {

/// Largest number of age bins (per-step factors live on the stack).
inline constexpr std::size_t max_bins = 64;

enum class ObjectiveRate { jaumann, green_naghdi };
enum class StiffnessModel { isotropic, fabric };

std::string to_string(ObjectiveRate r);                         ///< "jaumann", "green-naghdi"
std::string to_string(StiffnessModel m);                        ///< "isotropic", "fabric"
ObjectiveRate objective_rate_from_string(const std::string& s); ///< throws InputError
StiffnessModel stiffness_model_from_string(const std::string& s);

/// The contact fabric of one age bin, in the flow frame (default: isotropic).
struct Fabric {
  /// The 15 independent components of <n (x) n (x) n (x) n>, in this order.
  static constexpr const char* nnnn_order[15] = {"xxxx", "yyyy", "zzzz", "xxyy", "xxzz",
                                                 "yyzz", "xxxy", "xxxz", "xyyy", "yyyz",
                                                 "xzzz", "yzzz", "xxyz", "xyyz", "xyzz"};
  Mat3 nn = Mat3::Identity() / 3.0; ///< <n (x) n>, trace 1
  std::array<double, 15> nnnn = {0.2, 0.2, 0.2, 1.0 / 15, 1.0 / 15, 1.0 / 15, 0, 0,
                                 0,   0,   0,   0,        0,        0,        0};
  /// <n n n n> as the Mandel 6x6 of the map X -> <n n n n> : X.
  Mat6 nnnn_mandel() const;
  bool operator==(const Fabric& o) const { return nn == o.nn && nnnn == o.nnnn; }
};

/// Everything the law needs; read from and written to law.prm by coupling/law_prm.hpp.
struct Parameters {
  AgePartition partition = AgePartition::standard();
  /// The last `long_bins` bins hold long ages: rates of Eq. 23 (and Eqs. 24-25 when perturbed).
  std::size_t long_bins = 9;
  std::vector<double> population_rate; ///< 1/tau_g,k of each short bin [1/time]
  std::vector<double> stress_rate;     ///< 1/tau_S,k of each short bin [1/time]
  /// Per short bin (empty: all 0), the slopes r1 of the short-age rates in the shear rate:
  /// a short bin's rate at gamma_dot_eq is max(0, r0 + r1 gamma_dot_eq), r0 the rate above
  /// (its value at rest). Dimensionless (breaks per unit strain; docs/theory.md 3.2).
  std::vector<double> population_rate_slope;
  std::vector<double> stress_rate_slope;
  /// gamma_s >= 0: a negative slope acts only up to gamma_dot_eq = gamma_s, the rate stays at
  /// r0 + r1 gamma_s above it (a fall measured over the calibrated rates is not extrapolated
  /// towards 0; positive slopes, the quasi-static limit, continue). 0: no limit. `enduring fit`
  /// sets it to the fastest calibrated rate.
  double slope_limit_rate = 0.0;
  double c_s = 2.0; ///< long-age Weissenberg number, tau gamma_dot_eq = c_s
  /// Long-age stress Weissenberg number: the long bins lose stress at gamma_dot_eq/c_S (their
  /// contacts unload before they break, docs/theory.md 3.2); 0: c_S = c_s (Eq. 23 for both).
  double c_S = 0.0;
  double shear_rate_min = 1e-6; ///< gamma_dot_min in gamma_dot_eq [1/time]
  double c_p = 0.0;             ///< Eq. 24: 1/tau_g = c_p/a under perturbation
  double c_f = 0.0;             ///< Eq. 25: force change c_f/a under perturbation

  StiffnessModel stiffness = StiffnessModel::isotropic;
  /// Per bin: isotropic, the per-contact shear modulus G_k (G = 2 G_k I_sym); fabric, the
  /// per-contact normal stiffness scale g_k = k_n d^2 of the fabric estimate.
  std::vector<double> stiffness_scale;
  /// Rate-dependent stiffness (docs/theory.md 3.3b; empty: none): per bin the scale at and
  /// above the fast node rate; `stiffness_scale` then holds the scale at and below the slow
  /// node rate, and between them the scale is linear in ln gamma_dot_eq. Constant outside the
  /// nodes (the calibrated range, so nothing is extrapolated).
  std::vector<double> stiffness_scale_fast;
  double stiffness_rate_slow = 0.0, stiffness_rate_fast = 0.0; ///< the node rates [1/time]
  /// Strain-age stiffness (docs/theory.md 3.3c; 0: none): gamma_r > 0 indexes a cohort's stiffness
  /// map (scale, fabric, dashpot map) by its stiffness age e/gamma_r, e = int gamma_dot_eq dt its
  /// contacts' mean strain since birth, instead of by its age. Bin k of the age partition is then
  /// the strain interval gamma_r [lower_k, upper_k); at gamma_dot_eq = gamma_r the two coincide.
  /// The rates and the collisional pressure stay in age. Not with Stiffness scales fast.
  double stiffness_strain_rate = 0.0;
  /// Unloading per unit strain (docs/theory.md 3.3d; empty: none; needs a strain-age stiffness):
  /// U_j >= 0 per stiffness bin, a cohort whose stiffness age lies in bin j loses stress at
  /// U_j gamma_dot_eq on top of its age bin's stress rate, so its stress per contact follows
  /// the strain it has seen.
  std::vector<double> unloading_per_strain;
  double tangential_ratio = 0.0; ///< fabric: k_t/k_n
  /// Per bin (empty: none), q_k >= 0: collisional pressure loading, a contact of bin k gains
  /// the isotropic stress -q_k gamma_dot_eq I per unit time (approach velocities from the
  /// velocity fluctuations, ~ gamma_dot d, isotropic: docs/theory.md 3.3).
  std::vector<double> pressure_rate;
  std::vector<Fabric> fabric; ///< fabric: one per bin, flow frame
  /// Contact viscosity eta >= 0 (Kelvin-Voigt dashpots in parallel with every contact's springs,
  /// docs/theory.md 3.3a): a cohort of n contacts in bin k carries the instantaneous viscous
  /// stress n eta E_k : D, E_k the bin's stiffness map at unit scale (fabric: N4 + alpha (sym(D A)
  /// - N4); isotropic: 2 I_sym), turned with the cohort's frame. Not history. 0: none.
  double viscosity = 0.0;

  double formation_rest = 0.0;        ///< formation rate nu = nu_0 + nu_1 gamma_dot_eq^beta
  double formation_coefficient = 0.0; ///< nu_1
  double formation_exponent = 1.0;    ///< beta
  /// gamma_q >= 0: below it the formation rate per unit strain is constant (beta = 1), the
  /// quasi-static limit, continuous at gamma_q: nu = nu_0 + nu_1 gamma_q^beta (gamma_dot_eq /
  /// gamma_q) (docs/theory.md 3.4). `enduring fit` sets it to the lowest calibrated rate, so
  /// the fitted power law is not extrapolated below the data. 0: the power law everywhere.
  double formation_quasistatic_rate = 0.0;
  /// Onset (dashpot) stress per new contact per unit gamma_dot_eq, flow frame, compressive.
  Mat3 onset_stress = Mat3::Zero();

  ObjectiveRate objective_rate = ObjectiveRate::jaumann;
  bool tension_clamp = true; ///< project each cohort's stress onto the compressive cone
  /// Cut cohorts at the age-bin edges before each step (docs/theory.md 3.7): no merge-cycle
  /// stiffness swing and exact steady populations, at about 3x the cost of a step in steady
  /// shear (10.7 against 3.8 us). Off by default.
  bool cut_at_edges = false;
  std::size_t max_cohorts = 64; ///< capacity of the state (reserved once)

  std::size_t bins() const { return partition.size(); }
  std::size_t short_bins() const { return bins() - long_bins; }
  double c_l() const { return c_p - c_f; }                   ///< Eq. 28's exponent
  double c_S_value() const { return c_S > 0.0 ? c_S : c_s; } ///< c_S, or c_s when unset
  double pressure_rate_of(std::size_t k) const {
    return pressure_rate.empty() ? 0.0 : pressure_rate[k];
  }
  /// 1/tau_g,k and 1/tau_S,k of short bin k at gamma_dot_eq: max(0, r0 + r1 gamma_dot_eq).
  double population_rate_at(std::size_t k, double gamma_dot_eq) const {
    return short_rate(population_rate, population_rate_slope, k, gamma_dot_eq);
  }
  double stress_rate_at(std::size_t k, double gamma_dot_eq) const {
    return short_rate(stress_rate, stress_rate_slope, k, gamma_dot_eq);
  }
  /// 1/tau_g,k, 1/tau_S,k: max(0, r0 + r1 g), g = gamma_dot_eq, or min(gamma_dot_eq, gamma_s)
  /// for a negative r1 with a limit gamma_s > 0.
  /// Their slopes r1 (0 when none, or where the rate is clamped at 0).
  double population_rate_slope_at(std::size_t k, double gamma_dot_eq) const {
    return short_slope(population_rate, population_rate_slope, k, gamma_dot_eq);
  }
  double stress_rate_slope_at(std::size_t k, double gamma_dot_eq) const {
    return short_slope(stress_rate, stress_rate_slope, k, gamma_dot_eq);
  }
  bool rate_dependent_stiffness() const { return !stiffness_scale_fast.empty(); }
  bool strain_age_stiffness() const { return stiffness_strain_rate > 0.0; }
  bool strain_unloading() const { return !unloading_per_strain.empty(); }
  /// The fast node's weight w at gamma_dot_eq: 0 at and below the slow node, 1 at and above the
  /// fast one, ln(gd / slow) / ln(fast / slow) between; and dw/dgd (0 outside the nodes).
  double stiffness_weight(double gamma_dot_eq) const;
  double stiffness_weight_derivative(double gamma_dot_eq) const;
  /// Bin k's stiffness scale at gamma_dot_eq: (1 - w) g_slow + w g_fast, or g when
  /// rate-independent.
  double stiffness_scale_at(std::size_t k, double gamma_dot_eq) const {
    return stiffness_scale_with_weight(k, stiffness_weight(gamma_dot_eq));
  }
  /// The same at a known weight w (the law's step computes w once per step).
  double stiffness_scale_with_weight(std::size_t k, double w) const {
    return rate_dependent_stiffness() ? (1.0 - w) * stiffness_scale[k] + w * stiffness_scale_fast[k]
                                      : stiffness_scale[k];
  }
  bool rate_dependent_short_rates() const {
    return !population_rate_slope.empty() || !stress_rate_slope.empty();
  }
  double formation_rate(double gamma_dot_eq) const;
  /// d nu / d gamma_dot_eq (0 at gamma_dot_eq = 0 for beta > 1, as the power law).
  double formation_rate_derivative(double gamma_dot_eq) const;

  /// Throws InputError naming the law.prm key, the value and what is allowed.
  void validate() const;
  /// The documented law.prm defaults (illustrative; `enduring fit` writes calibrated values).
  static Parameters example();

  bool operator==(const Parameters& o) const;

private:
  /// The shear rate a slope acts at, and whether it is past the limit.
  double slope_rate(double r1, double gd) const {
    return r1 < 0.0 && slope_limit_rate > 0.0 ? std::min(gd, slope_limit_rate) : gd;
  }
  double short_rate(const std::vector<double>& r0, const std::vector<double>& r1, std::size_t k,
                    double gd) const {
    return r1.empty() ? r0[k] : std::max(0.0, r0[k] + r1[k] * slope_rate(r1[k], gd));
  }
  double short_slope(const std::vector<double>& r0, const std::vector<double>& r1, std::size_t k,
                     double gd) const {
    if (r1.empty() || r0[k] + r1[k] * slope_rate(r1[k], gd) <= 0.0)
      return 0.0;
    return r1[k] < 0.0 && slope_limit_rate > 0.0 && gd > slope_limit_rate ? 0.0 : r1[k];
  }
};

/// Contacts born in one age interval. Its stress is stored in the cohort's own frame R (which
/// turns with the material): the spatial stress is R S R^T.
struct Cohort {
  double n = 0.0;         ///< contacts per volume
  double age = 0.0;       ///< n-weighted mean age: where its rates are evaluated
  double age_lo = 0.0;    ///< youngest contact
  double age_hi = 0.0;    ///< oldest contact
  double strain = 0.0;    ///< n-weighted mean strain int gamma_dot_eq dt since birth (3.3c)
  double strain_lo = 0.0; ///< least strained contact (the youngest under steady shear)
  double strain_hi = 0.0; ///< most strained contact
  Mat3 S = Mat3::Zero();  ///< stress in the cohort frame
  /// The first moment of the stress over its contacts' ages about the mean age, sum_c (a_c -
  /// age) S_c, cohort frame: how the stress per contact varies along the cohort, for cutting
  /// it at bin edges (docs/theory.md 3.7). 0 for a cohort of one age, and kept only with the cuts
  /// (Parameters::cut_at_edges).
  Mat3 T = Mat3::Zero();
  Mat3 R = Mat3::Identity(); ///< cohort frame: columns = its flow, vorticity, gradient axes
  Mat3 spatial_stress() const { return R * S * R.transpose(); }
};

/// The law's history at one material point (plain data; the Law updates it).
struct State {
  std::vector<Cohort> cohorts; ///< oldest first
  /// Where new contacts are born: columns are the flow, vorticity and gradient directions in
  /// space at the middle of the next step (the instant L stands for). Set by the caller:
  /// identity for simple shear v_x = gamma_dot z; (e_theta, e_z, e_r) at a point of the Couette
  /// cell. add_cohort() uses it as the frame at the current time.
  Mat3 flow_frame = Mat3::Identity();
  Mat3 F = Mat3::Identity(); ///< deformation gradient since the start (Green-Naghdi only)
  /// The contacts' viscous stress sum_c n_c R_c (E_k : R_c^T D R_c) R_c^T of the last step (its D,
  /// the populations and frames at its end, before merging); zero before the first step or
  /// without viscosity. Part of stress(), not history: the next step replaces it.
  Mat3 viscous = Mat3::Zero();
  double time = 0.0; ///< time since the start (birth times = time - age)
};

class Law {
public:
  /// Validates the parameters (InputError) and precomputes per-bin stiffnesses.
  explicit Law(Parameters p);
  const Parameters& parameters() const { return p_; }

  /// An empty state with room for max_cohorts cohorts (+1 for the newborn).
  State initial_state() const;
  /// Adds a cohort of n contacts of one age a carrying the spatial stress S, in the state's
  /// flow frame (tests, and starting from a DEM spectrum). It is kept in age order. Its strain
  /// is a times the strain-age stiffness's reference rate (as if sheared at it; 0 without).
  void add_cohort(State& s, double n, double age, const Mat3& spatial_stress) const;

  /// Advances every cohort by dt under a velocity gradient L held constant over the step,
  /// ages them, opens the newborn cohort and merges where allowed. perturbed switches on the
  /// slow rates of Eqs. 24-25. If tangent is given it receives d sigma_{n+1} / d D (Mandel
  /// 6x6 at fixed W, docs/theory.md "Tangent").
  void step(State& s, const Mat3& L, double dt, bool perturbed, Mat6* tangent = nullptr) const;
  /// The consistent tangent of the step from s (s itself is not changed).
  Mat6 tangent(const State& s, const Mat3& L, double dt, bool perturbed) const;

  /// sigma = sum over cohorts (Eq. 12), spatial frame, plus the viscous stress of the last step.
  Mat3 stress(const State& s) const;
  /// Population and the cohorts' (spring) stress summed onto the age partition (the viscous
  /// stress of the last step is not in it: State::viscous).
  AgeTotals totals(const State& s) const;
  /// Per-contact viscous map of bin k, Mandel 6x6 (eta E_k; zero without viscosity).
  const Mat6& viscous_map(std::size_t k) const { return viscous_[k]; }

  /// Per-contact stiffness of bin k as a Mandel 6x6 (d<f r>/dt = G : D in the cohort frame); with
  /// a rate-dependent stiffness, at and below the slow node rate; with a strain-age stiffness,
  /// of stiffness-age bin k.
  const Mat6& stiffness(std::size_t k) const { return stiffness_[k]; }

  /// Exact integrals of the population and stress rates over ages [a0, a1] at gamma_dot_eq gd,
  /// with their derivatives with respect to gd (Eqs. 23-25).
  struct RateIntegrals {
    double population = 0.0, stress = 0.0;
    double d_population = 0.0, d_stress = 0.0;
  };
  RateIntegrals integrate_rates(double a0, double a1, double gamma_dot_eq, bool perturbed) const;
  /// The same with the bin of a0 known.
  RateIntegrals integrate_rates(double a0, double a1, double gamma_dot_eq, bool perturbed,
                                std::size_t first_bin) const;

private:
  /// gamma_r int_{s0}^{s1} U(s) ds over the stiffness ages [s0, s1] (3.3d), exact for the
  /// piecewise-constant U_j; *U_end receives U at s1 (from below), d/ds1 / gamma_r.
  double strain_unloading(double s0, double s1, double* U_end) const;
  bool rates_age_independent(std::size_t bin, bool perturbed) const;
  /// Mean per-contact stiffness over the ages [a0, a1] a cohort passes in one step when it
  /// crosses an edge (exact for the piecewise-constant G_k); first = bin of a0.
  const Mat6& mean_stiffness(const Mat6* G, double a0, double a1, std::size_t first,
                             Mat6& scratch) const;
  /// The same for the newborn cohort, weighted by how long each age is held in the step.
  const Mat6& newborn_stiffness(const Mat6* G, double dt, Mat6& scratch) const;
  /// The same two averages for the collisional pressure rates q_k.
  double mean_pressure_rate(double a0, double a1, std::size_t first) const;
  double newborn_pressure_rate(double dt) const;
  void merge(State& s, bool perturbed) const;
  /// Cuts every cohort wider than dt at the age edges it reaches in the next step, before the
  /// step (docs/theory.md 3.7): the contacts that will cross an edge in it form their own part
  /// (narrower than dt, stepped across the edge as one cohort), so that no wide cohort switches
  /// its map and rates at once. Populations by the truncated-exponential reconstruction. Only in
  /// bins whose rates do not depend on age (where merge() makes cohorts wide).
  void cut_at_edges(State& s, double dt, double gamma_dot_eq, bool perturbed) const;
  /// The ages (descending, inside (age_lo, age_hi)) where cut_at_edges cuts c; at most
  /// max_cuts, their number returned.
  static constexpr std::size_t max_cuts = 8;
  std::size_t cut_points(const Cohort& c, double dt, bool perturbed, double* cuts) const;

  /// Bin of age a (inline: the hot loop's lookup). upper_[k] is bin k's upper edge.
  std::size_t bin_of(double a) const {
    return static_cast<std::size_t>(std::upper_bound(upper_.begin(), upper_.end() - 1, a) -
                                    upper_.begin());
  }

  Parameters p_;
  std::vector<Mat6> stiffness_, viscous_;
  std::vector<Mat6> stiffness_difference_; ///< rate-dependent stiffness: G_fast,k - G_slow,k
  std::vector<double> upper_, pressure_;
  bool any_pressure_ = false, any_viscosity_ = false;
};

/// gamma_dot_eq = sqrt(2 D:D + gamma_dot_min^2) (Eq. 23, regularized).
double equivalent_shear_rate(const Mat3& D, double shear_rate_min);

/// Projects a symmetric S onto the negative semidefinite cone (no tensile normal stress along
/// any direction: n.S.n <= 0 for all n). Returns true if S changed; dP, if given, receives the
/// Mandel derivative of the projection at S (identity when it did not change).
bool project_compressive(Mat3& S, Mat6* dP = nullptr);

/// exp(A) of a 3x3 matrix (scaling and squaring); exactly orthogonal use goes through
/// spin_rotation instead.
Mat3 expm(const Mat3& A);
/// exp(W h) for a skew W by Rodrigues' formula: an exactly orthogonal rotation.
Mat3 spin_rotation(const Mat3& W, double h);
/// The rotation of the polar decomposition F = R U (det F > 0).
Mat3 polar_rotation(const Mat3& F);

} // namespace enduring::law
