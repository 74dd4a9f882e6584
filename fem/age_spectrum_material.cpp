#include "fem/age_spectrum_material.hpp"

#include <sstream>
#include <utility>

namespace enduring::fem {

namespace {

struct AgeSpectrumState final : MaterialState {
  law::State committed, trial;
  law::State probe; // scratch for the spin differences (keeps its capacity)
  Mat3 committed_stress = Mat3::Zero(), trial_stress = Mat3::Zero();
  void commit() override {
    committed = trial;
    committed_stress = trial_stress;
  }
  void revert() override {
    trial = committed;
    trial_stress = committed_stress;
  }
  Mat3 stress() const override { return committed_stress; }
};

} // namespace

AgeSpectrumMaterial::AgeSpectrumMaterial(law::Parameters p)
    : law_(std::move(p)), initial_(law_.initial_state()) {
  initial_.flow_frame = couette_flow_frame();
}

AgeSpectrumMaterial::AgeSpectrumMaterial(law::Parameters p, law::State initial)
    : law_(std::move(p)), initial_(std::move(initial)) {
  initial_.flow_frame = couette_flow_frame();
}

Mat3 AgeSpectrumMaterial::couette_flow_frame() {
  Mat3 f;
  f << 0, 0, 1, // columns: e_theta, e_z, e_r in (e_r, e_theta, e_z)
      1, 0, 0,  //
      0, 1, 0;
  return f;
}

std::unique_ptr<MaterialState> AgeSpectrumMaterial::create_state() const {
  auto s = std::make_unique<AgeSpectrumState>();
  s->committed = s->trial = s->probe = initial_;
  s->committed_stress = s->trial_stress = law_.stress(initial_);
  return s;
}

MaterialResponse AgeSpectrumMaterial::step(MaterialState& state, const Mat3& L, double dt,
                                           bool perturbed) const {
  auto& s = static_cast<AgeSpectrumState&>(state);
  law::Mat6 dsigma_dD;
  s.trial = s.committed;
  law_.step(s.trial, L, dt, perturbed, &dsigma_dD);
  MaterialResponse r;
  r.stress = law_.stress(s.trial);
  s.trial_stress = r.stress;
  // d sigma / d L_kl = d sigma/dD : sym(E_kl) + d sigma/dW : skew(E_kl).
  for (int k = 0; k < 3; ++k)
    for (int l = 0; l < 3; ++l) {
      Mat3 E = Mat3::Zero();
      E(k, l) = 1.0;
      const Mat3 column = law::mandel::mat(dsigma_dD * law::mandel::vec(sym(E)));
      for (int i = 0; i < 9; ++i)
        r.tangent(i, 3 * k + l) = column(i / 3, i % 3);
    }
  const double h = 1e-8 / dt; // spin increment: rotation angle 1e-8 over the step
  for (int k = 0; k < 3; ++k)
    for (int l = k + 1; l < 3; ++l) {
      Mat3 A = Mat3::Zero(); // W -> W + h A with A = E_kl - E_lk, D unchanged
      A(k, l) = 1.0;
      A(l, k) = -1.0;
      s.probe = s.committed;
      law_.step(s.probe, L + h * A, dt, perturbed);
      const Mat3 dsigma_dA = (law_.stress(s.probe) - r.stress) / h;
      // skew(E_kl) = A / 2, skew(E_lk) = -A / 2.
      for (int i = 0; i < 9; ++i) {
        r.tangent(i, 3 * k + l) += 0.5 * dsigma_dA(i / 3, i % 3);
        r.tangent(i, 3 * l + k) -= 0.5 * dsigma_dA(i / 3, i % 3);
      }
    }
  return r;
}

std::string AgeSpectrumMaterial::describe() const {
  const law::Parameters& p = law_.parameters();
  std::ostringstream o;
  o.precision(17);
  o << "age-spectrum law (coupling/): " << p.bins() << " age bins (" << p.long_bins
    << " long), stiffness " << law::to_string(p.stiffness) << ", objective rate "
    << law::to_string(p.objective_rate) << ", c_s = " << p.c_s << ", c_p = " << p.c_p
    << ", c_f = " << p.c_f;
  return o.str();
}

} // namespace enduring::fem
