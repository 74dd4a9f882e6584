#include "fem/law_units.hpp"

namespace enduring::fem {

namespace {

// Dimension exponents (length, mass, time) of the law's quantities.
struct Dim {
  double L, M, T;
};
constexpr Dim time_d{0, 0, 1}, rate_d{0, 0, -1}, energy_d{2, 1, -2}, stress_d{-1, 1, -2},
    number_density_d{-3, 0, 0};
constexpr Dim times(Dim a, Dim b) {
  return {a.L + b.L, a.M + b.M, a.T + b.T};
}

// The factor that takes a value of dimension d in the direction asked.
double factor(const units::SIScale& scale, Dim d, UnitDirection direction) {
  const double u = scale.unit(d.L, d.M, d.T);
  return direction == UnitDirection::to_si ? u : 1.0 / u;
}

} // namespace

law::Parameters convert_law(const law::Parameters& p, const units::SIScale& scale,
                            UnitDirection direction) {
  const auto f = [&](Dim d) { return factor(scale, d, direction); };
  law::Parameters q = p;
  std::vector<double> edges = p.partition.interior_edges();
  for (double& a : edges)
    a *= f(time_d);
  q.partition = AgePartition(edges);
  for (double& r : q.population_rate)
    r *= f(rate_d);
  for (double& r : q.stress_rate)
    r *= f(rate_d);
  // Population rate slopes, Stress rate slopes: breaks per unit strain, dimensionless.
  q.slope_limit_rate *= f(rate_d);
  q.shear_rate_min *= f(rate_d);
  for (double& g : q.stiffness_scale)
    g *= f(energy_d);
  for (double& g : q.stiffness_scale_fast)
    g *= f(energy_d);
  q.stiffness_rate_slow *= f(rate_d);
  q.stiffness_rate_fast *= f(rate_d);
  q.stiffness_strain_rate *= f(rate_d); // Cohort::strain is dimensionless
  for (double& r : q.pressure_rate)
    r *= f(energy_d);
  const Dim nu_d = times(number_density_d, rate_d);
  q.formation_rest *= f(nu_d);
  // nu_1 gamma_dot^beta is a formation rate: nu_1 has (n / time) time^beta.
  q.formation_coefficient *= f({nu_d.L, nu_d.M, nu_d.T + p.formation_exponent});
  q.formation_quasistatic_rate *= f(rate_d);
  q.onset_stress *= f(times(energy_d, time_d));
  q.viscosity *= f(times(energy_d, time_d)); // stress x volume x time per contact (3.3a)
  return q;
}

law::State convert_law_state(const law::State& s, const units::SIScale& scale,
                             UnitDirection direction) {
  const auto f = [&](Dim d) { return factor(scale, d, direction); };
  law::State q = s;
  for (law::Cohort& c : q.cohorts) {
    c.n *= f(number_density_d);
    c.age *= f(time_d);
    c.age_lo *= f(time_d);
    c.age_hi *= f(time_d);
    c.S *= f(stress_d);
  }
  q.time *= f(time_d);
  q.viscous *= f(stress_d);
  return q;
}

MaxwellParameters convert_maxwell(const MaxwellParameters& m, const units::SIScale& scale,
                                  UnitDirection direction) {
  const auto f = [&](Dim d) { return factor(scale, d, direction); };
  MaxwellParameters q = m;
  q.shear_modulus *= f(stress_d);
  q.relaxation_time *= f(time_d);
  q.regularization_rate *= f(rate_d);
  return q;
}

} // namespace enduring::fem
