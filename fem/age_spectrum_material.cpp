#include "fem/age_spectrum_material.hpp"

#include <sstream>
#include <stdexcept>
#include <utility>

namespace enduring::fem {

namespace {

// One law state per point, with its stress cached so that stress() does not sum the cohorts
// again. The trial lives in the material's scratch (shared by all points): commit() accepts it
// only if the last step() of the material was on this state.
struct AgeSpectrumState final : MaterialState {
  law::State committed;
  Mat3 committed_stress = Mat3::Zero();
  const law::Law* law = nullptr;
  AgeSpectrumMaterial::Scratch* scratch = nullptr;
  void commit() override {
    if (scratch->owner != this)
      throw std::logic_error("AgeSpectrumMaterial: commit() without a step() of this state (the "
                             "trial is shared: commit right after the step, or use advance())");
    committed = scratch->trial;
    committed_stress = scratch->trial_stress;
    scratch->owner = nullptr;
  }
  void revert() override {
    if (scratch->owner == this)
      scratch->owner = nullptr;
  }
  Mat3 stress() const override { return committed_stress; }

  // Layout: cohort count, then per cohort n, age, age_lo, age_hi, S (9), R (9), strain, strain_lo,
  // strain_hi (3.3c), T (9, the stress moment over age, 3.7); flow frame
  // (9), F (9), time, the last step's viscous stress (9, docs/theory.md 3.3a). Everything the
  // law reads and the stress it reports, bit for bit.
  static constexpr std::size_t per_cohort = 34, fixed = 28;
  void save(std::vector<double>& out) const override {
    const law::State& s = committed;
    out.push_back(static_cast<double>(s.cohorts.size()));
    for (const law::Cohort& c : s.cohorts) {
      out.insert(out.end(), {c.n, c.age, c.age_lo, c.age_hi});
      out.insert(out.end(), c.S.data(), c.S.data() + 9);
      out.insert(out.end(), c.R.data(), c.R.data() + 9);
      out.insert(out.end(), {c.strain, c.strain_lo, c.strain_hi});
      out.insert(out.end(), c.T.data(), c.T.data() + 9);
    }
    out.insert(out.end(), s.flow_frame.data(), s.flow_frame.data() + 9);
    out.insert(out.end(), s.F.data(), s.F.data() + 9);
    out.push_back(s.time);
    out.insert(out.end(), s.viscous.data(), s.viscous.data() + 9);
  }
  const double* restore(const double* in, const double* end) override {
    if (end - in < 1)
      throw std::runtime_error("AgeSpectrumMaterial: checkpoint data too short");
    const auto n = static_cast<std::size_t>(*in++);
    if (static_cast<std::size_t>(end - in) < n * per_cohort + fixed)
      throw std::runtime_error("AgeSpectrumMaterial: checkpoint data too short");
    law::State& s = committed;
    s.cohorts.resize(n);
    for (law::Cohort& c : s.cohorts) {
      c.n = in[0];
      c.age = in[1];
      c.age_lo = in[2];
      c.age_hi = in[3];
      c.S = Eigen::Map<const Mat3>(in + 4);
      c.R = Eigen::Map<const Mat3>(in + 13);
      c.strain = in[22];
      c.strain_lo = in[23];
      c.strain_hi = in[24];
      c.T = Eigen::Map<const Mat3>(in + 25);
      in += per_cohort;
    }
    s.flow_frame = Eigen::Map<const Mat3>(in);
    s.F = Eigen::Map<const Mat3>(in + 9);
    s.time = in[18];
    s.viscous = Eigen::Map<const Mat3>(in + 19);
    committed_stress = law->stress(committed);
    revert();
    return in + fixed;
  }
  std::size_t bytes() const override {
    return sizeof(*this) + committed.cohorts.capacity() * sizeof(law::Cohort);
  }
};

} // namespace

AgeSpectrumMaterial::AgeSpectrumMaterial(law::Parameters p)
    : law_(std::move(p)), initial_(law_.initial_state()) {
  scratch_.trial = scratch_.probe = law_.initial_state();
  initial_.flow_frame = couette_flow_frame();
}

AgeSpectrumMaterial::AgeSpectrumMaterial(law::Parameters p, law::State initial)
    : law_(std::move(p)), initial_(std::move(initial)) {
  scratch_.trial = scratch_.probe = law_.initial_state();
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
  s->law = &law_;
  s->scratch = &scratch_;
  s->committed = initial_;
  s->committed_stress = law_.stress(initial_);
  return s;
}

MaterialResponse AgeSpectrumMaterial::step(MaterialState& state, const Mat3& L, double dt,
                                           bool perturbed) const {
  return step(state, L, dt, perturbed, all_tangent_columns);
}

MaterialResponse AgeSpectrumMaterial::step(MaterialState& state, const Mat3& L, double dt,
                                           bool perturbed, TangentColumns columns) const {
  auto& s = static_cast<AgeSpectrumState&>(state);
  law::Mat6 dsigma_dD;
  law::State& trial = scratch_.trial;
  trial = s.committed;
  law_.step(trial, L, dt, perturbed, &dsigma_dD);
  MaterialResponse r;
  r.stress = law_.stress(trial);
  scratch_.trial_stress = r.stress;
  scratch_.owner = &s;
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
      if (!(columns & ((1u << (3 * k + l)) | (1u << (3 * l + k)))))
        continue;
      Mat3 A = Mat3::Zero(); // W -> W + h A with A = E_kl - E_lk, D unchanged
      A(k, l) = 1.0;
      A(l, k) = -1.0;
      law::State& probe = scratch_.probe;
      probe = s.committed;
      law_.step(probe, L + h * A, dt, perturbed);
      const Mat3 dsigma_dA = (law_.stress(probe) - r.stress) / h;
      // skew(E_kl) = A / 2, skew(E_lk) = -A / 2.
      for (int i = 0; i < 9; ++i) {
        r.tangent(i, 3 * k + l) += 0.5 * dsigma_dA(i / 3, i % 3);
        r.tangent(i, 3 * l + k) -= 0.5 * dsigma_dA(i / 3, i % 3);
      }
    }
  return r;
}

Mat3 AgeSpectrumMaterial::advance(MaterialState& state, const Mat3& L, double dt,
                                  bool perturbed) const {
  auto& s = static_cast<AgeSpectrumState&>(state);
  if (scratch_.owner == &s)
    scratch_.owner = nullptr;
  law_.step(s.committed, L, dt, perturbed);
  s.committed_stress = law_.stress(s.committed);
  return s.committed_stress;
}

std::size_t AgeSpectrumMaterial::shared_bytes() const {
  return sizeof(*this) + (initial_.cohorts.capacity() + scratch_.trial.cohorts.capacity() +
                          scratch_.probe.cohorts.capacity()) *
                             sizeof(law::Cohort);
}

std::string AgeSpectrumMaterial::describe() const {
  const law::Parameters& p = law_.parameters();
  std::ostringstream o;
  o.precision(17);
  o << "age-spectrum law (coupling/): " << p.bins() << " age bins (" << p.long_bins
    << " long), stiffness " << law::to_string(p.stiffness) << ", objective rate "
    << law::to_string(p.objective_rate) << ", c_s = " << p.c_s << ", c_p = " << p.c_p << ", c_f = "
    << p.c_f
    // The state's layout (save/restore): part of a checkpoint's identity, so a checkpoint of
    // the layout before the stress moment (2026-12-24) is refused in one line.
    << ", state layout 2 (per cohort 34 values: with the stress moment)";
  return o.str();
}

} // namespace enduring::fem
