#include "fem/maxwell.hpp"

#include "common/error.hpp"

#include <unsupported/Eigen/AutoDiff>

#include <cmath>
#include <sstream>
#include <stdexcept>

namespace enduring::fem {

namespace {

using AD = Eigen::AutoDiffScalar<Eigen::Matrix<double, 9, 1>>;
template <typename S> using M3 = Eigen::Matrix<S, 3, 3>;

struct MaxwellState final : MaterialState {
  Mat3 committed = Mat3::Zero(), trial = Mat3::Zero();
  void commit() override { committed = trial; }
  void revert() override { trial = committed; }
  Mat3 stress() const override { return committed; }
  void save(std::vector<double>& out) const override {
    out.insert(out.end(), committed.data(), committed.data() + 9);
  }
  const double* restore(const double* in, const double* end) override {
    if (end - in < 9)
      throw std::runtime_error("JaumannMaxwell: checkpoint data too short");
    committed = trial = Eigen::Map<const Mat3>(in);
    return in + 9;
  }
  std::size_t bytes() const override { return sizeof(*this); }
};

// 1 - exp(-x) without cancellation for small x, with its derivative.
AD one_minus_exp_neg(const AD& x) {
  return AD(-std::expm1(-x.value()), x.derivatives() * std::exp(-x.value()));
}

// The update of the header comment, carrying d/dL.
template <typename S>
M3<S> maxwell_update(const MaxwellParameters& p, const Mat3& sigma_n, const M3<S>& L, double dt) {
  using std::sqrt;
  const M3<S> D = S(0.5) * (L + L.transpose());
  const M3<S> A = S(0.125 * dt) * (L - L.transpose()); // W dt / 4
  S tau = S(p.relaxation_time);
  if (p.relaxation == MaxwellParameters::Relaxation::rate) {
    S DD = S(0.0);
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j)
        DD += D(i, j) * D(i, j);
    tau = S(p.c_s) / sqrt(S(2.0) * DD + S(p.regularization_rate * p.regularization_rate));
  }
  const S one_minus_a = one_minus_exp_neg(S(dt) / tau);
  const S a = S(1.0) - one_minus_a;
  // Cayley map of a skew matrix in closed form: (I - A)^{-1}(I + A) = I + 2 (A + A^2)/(1 + |A|^2)
  // with |A|^2 = A_01^2 + A_02^2 + A_12^2 (the squared axial vector).
  const S s = A(0, 1) * A(0, 1) + A(0, 2) * A(0, 2) + A(1, 2) * A(1, 2);
  const M3<S> Qh = M3<S>::Identity() + (S(2.0) / (S(1.0) + s)) * (A + A * A);
  const M3<S> Q = Qh * Qh;
  const M3<S> sn = sigma_n.cast<S>();
  const M3<S> out = a * (Q * sn * Q.transpose()) +
                    (S(2.0 * p.shear_modulus) * tau * one_minus_a) * (Qh * D * Qh.transpose());
  return S(0.5) * (out + out.transpose());
}

void require_positive(double v, const std::string& key) {
  if (!(v > 0.0) || !std::isfinite(v)) {
    std::ostringstream o;
    o << v;
    throw InputError("Maxwell material/" + key, o.str(), "a positive number");
  }
}

} // namespace

JaumannMaxwell::JaumannMaxwell(const MaxwellParameters& p) : p_(p) {
  require_positive(p.shear_modulus, "Shear modulus");
  if (p.relaxation == MaxwellParameters::Relaxation::constant) {
    require_positive(p.relaxation_time, "Relaxation time");
  } else {
    require_positive(p.c_s, "c_s");
    require_positive(p.regularization_rate, "Regularization rate");
  }
}

std::unique_ptr<MaterialState> JaumannMaxwell::create_state() const {
  return std::make_unique<MaxwellState>();
}

MaterialResponse JaumannMaxwell::step(MaterialState& state, const Mat3& L, double dt,
                                      bool /*perturbed*/) const {
  auto& s = static_cast<MaxwellState&>(state);
  M3<AD> Lad;
  for (int k = 0; k < 3; ++k)
    for (int l = 0; l < 3; ++l)
      Lad(k, l) = AD(L(k, l), 9, 3 * k + l);
  const M3<AD> out = maxwell_update(p_, s.committed, Lad, dt);
  MaterialResponse r;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      r.stress(i, j) = out(i, j).value();
      r.tangent.row(3 * i + j) = out(i, j).derivatives().transpose();
    }
  s.trial = r.stress;
  return r;
}

std::string JaumannMaxwell::describe() const {
  std::ostringstream o;
  o.precision(17);
  o << "Jaumann-Maxwell single cohort: G = " << p_.shear_modulus;
  if (p_.relaxation == MaxwellParameters::Relaxation::constant)
    o << ", tau = " << p_.relaxation_time;
  else
    o << ", tau = c_s / gamma_eq with c_s = " << p_.c_s << ", gamma_0 = " << p_.regularization_rate;
  return o.str();
}

} // namespace enduring::fem
