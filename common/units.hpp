// Units. The simulations run in the seed paper's nondimensional units (Sec. III): particle
// mass m = 1, radius R = 1, spring constant K_n = 2.0e5. The paper's time unit is "100 periods
// of the two-mass oscillator" pi sqrt(2 m R / K_n); with these values that is 0.9935 of the
// unit the code uses (t = 1). The conversion to SI below is the only one in the project.
#pragma once

#include <string>

namespace enduring::units {

inline constexpr double pi = 3.141592653589793238462643383279502884;

/// Paper defaults (Sec. III, Eq. 8, Fig. 1 caption).
inline constexpr double paper_mass = 1.0;
inline constexpr double paper_radius = 1.0;
inline constexpr double paper_Kn = 2.0e5;
inline constexpr double paper_Re = 20.04;
inline constexpr double paper_mu = 0.3;

/// Period pi sqrt(2 m R / K_n) of the two-mass oscillator on a spring K_n/R.
double oscillator_period(double m, double R, double Kn);
/// The paper's time unit, 100 oscillator periods, in code units (0.9935 for the defaults).
double paper_time_unit(double m = paper_mass, double R = paper_radius, double Kn = paper_Kn);

/// Kinds of quantity that have a conversion.
enum class Quantity {
  length,
  time,
  mass,
  velocity,
  rate, ///< shear rate, angular velocity
  acceleration,
  force,
  stress,
  energy,
  torque,
  density,       ///< mass per volume
  number_density ///< per volume
};

/// Parses "length", "stress", ...; throws InputError listing the allowed names.
Quantity quantity_from_string(const std::string& name);
std::string to_string(Quantity q);

/// Mapping of the nondimensional units to SI: the particle radius, the solid density and
/// the time unit. Defaults (ARCHITECTURE.md, paper Sec. IV end): 100 um sand, R = 50 um,
/// rho_s = 2650 kg/m^3, time unit 2 ms, hence a stress unit of about 6.9 Pa and
/// gamma_dot = 0.1 <-> 50 s^-1.
struct SIScale {
  double radius_m = 50e-6;
  double density_kg_m3 = 2650.0;
  double time_unit_s = 2e-3;

  double mass_kg() const; ///< m = rho 4/3 pi R^3
  /// SI value of one code unit of quantity q.
  double unit(Quantity q) const;
  double to_si(Quantity q, double code_value) const { return code_value * unit(q); }
  double from_si(Quantity q, double si_value) const { return si_value / unit(q); }
  /// SI unit symbol ("m", "Pa", "N m", ...).
  static std::string si_symbol(Quantity q);
  /// SI value of one code unit of a quantity of dimension length^L mass^M time^T; the
  /// exponents may be fractional (a coefficient of gamma_dot^beta has time^(beta - 1)).
  double unit(double L, double M, double T) const;
};

} // namespace enduring::units
