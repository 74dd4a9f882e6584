#include "fem/viscous_material.hpp"

#include <sstream>
#include <stdexcept>

namespace enduring::fem {

namespace {

// The inner state and the stretching of the committed and trial steps (the dashpot's stress
// 2 eta D belongs to the state's stress, so that torque and profiles include it).
struct ViscousState final : MaterialState {
  std::unique_ptr<MaterialState> inner;
  double eta = 0.0;
  Mat3 committed = Mat3::Zero(), trial = Mat3::Zero();
  void commit() override {
    inner->commit();
    committed = trial;
  }
  void revert() override {
    inner->revert();
    trial = committed;
  }
  Mat3 stress() const override { return inner->stress() + 2.0 * eta * committed; }
  void save(std::vector<double>& out) const override {
    inner->save(out);
    out.insert(out.end(), committed.data(), committed.data() + 9);
  }
  const double* restore(const double* in, const double* end) override {
    in = inner->restore(in, end);
    if (end - in < 9)
      throw std::runtime_error("ViscousMaterial: checkpoint data too short");
    committed = trial = Eigen::Map<const Mat3>(in);
    return in + 9;
  }
  std::size_t bytes() const override { return sizeof(*this) + inner->bytes(); }
};

ViscousState& cast(MaterialState& s) {
  return static_cast<ViscousState&>(s);
}

void add_dashpot(MaterialResponse& r, const Mat3& D, double eta) {
  r.stress += 2.0 * eta * D;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      r.tangent(3 * i + j, 3 * i + j) += eta;
      r.tangent(3 * i + j, 3 * j + i) += eta;
    }
}

} // namespace

ViscousMaterial::ViscousMaterial(std::shared_ptr<const Material> inner, double viscosity)
    : inner_(std::move(inner)), eta_(viscosity) {
  if (!(eta_ >= 0.0))
    throw std::invalid_argument("ViscousMaterial: viscosity must be >= 0");
}

std::unique_ptr<MaterialState> ViscousMaterial::create_state() const {
  auto s = std::make_unique<ViscousState>();
  s->inner = inner_->create_state();
  s->eta = eta_;
  return s;
}

MaterialResponse ViscousMaterial::step(MaterialState& state, const Mat3& L, double dt,
                                       bool perturbed) const {
  ViscousState& s = cast(state);
  MaterialResponse r = inner_->step(*s.inner, L, dt, perturbed);
  s.trial = 0.5 * (L + L.transpose());
  add_dashpot(r, s.trial, eta_);
  return r;
}

MaterialResponse ViscousMaterial::step(MaterialState& state, const Mat3& L, double dt,
                                       bool perturbed, TangentColumns columns) const {
  ViscousState& s = cast(state);
  MaterialResponse r = inner_->step(*s.inner, L, dt, perturbed, columns);
  s.trial = 0.5 * (L + L.transpose());
  add_dashpot(r, s.trial, eta_);
  return r;
}

Mat3 ViscousMaterial::advance(MaterialState& state, const Mat3& L, double dt,
                              bool perturbed) const {
  ViscousState& s = cast(state);
  const Mat3 sigma = inner_->advance(*s.inner, L, dt, perturbed);
  s.committed = s.trial = 0.5 * (L + L.transpose());
  return sigma + 2.0 * eta_ * s.committed;
}

std::string ViscousMaterial::describe() const {
  std::ostringstream o;
  o.precision(17);
  o << inner_->describe() << " + dashpot 2 eta D, eta = " << eta_;
  return o.str();
}

} // namespace enduring::fem
