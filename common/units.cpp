#include "common/units.hpp"

#include "common/error.hpp"

#include <cmath>

namespace enduring::units {

double oscillator_period(double m, double R, double Kn) {
  return pi * std::sqrt(2.0 * m * R / Kn);
}

double paper_time_unit(double m, double R, double Kn) {
  return 100.0 * oscillator_period(m, R, Kn);
}

namespace {
struct Entry {
  Quantity q;
  const char* name;
  const char* symbol;
  int L, M, T; // dimension exponents
};
constexpr Entry table[] = {
    {Quantity::length, "length", "m", 1, 0, 0},
    {Quantity::time, "time", "s", 0, 0, 1},
    {Quantity::mass, "mass", "kg", 0, 1, 0},
    {Quantity::velocity, "velocity", "m/s", 1, 0, -1},
    {Quantity::rate, "rate", "1/s", 0, 0, -1},
    {Quantity::acceleration, "acceleration", "m/s^2", 1, 0, -2},
    {Quantity::force, "force", "N", 1, 1, -2},
    {Quantity::stress, "stress", "Pa", -1, 1, -2},
    {Quantity::energy, "energy", "J", 2, 1, -2},
    {Quantity::torque, "torque", "N m", 2, 1, -2},
    {Quantity::density, "density", "kg/m^3", -3, 1, 0},
    {Quantity::number_density, "number_density", "1/m^3", -3, 0, 0},
};
const Entry& entry(Quantity q) {
  for (const auto& e : table)
    if (e.q == q)
      return e;
  throw std::logic_error("unknown quantity");
}
} // namespace

Quantity quantity_from_string(const std::string& name) {
  std::string allowed = "one of";
  for (const auto& e : table) {
    if (name == e.name)
      return e.q;
    allowed += std::string(" ") + e.name;
  }
  throw InputError("quantity", name, allowed);
}

std::string to_string(Quantity q) {
  return entry(q).name;
}

double SIScale::mass_kg() const {
  return density_kg_m3 * 4.0 / 3.0 * pi * radius_m * radius_m * radius_m;
}

double SIScale::unit(Quantity q) const {
  const Entry& e = entry(q);
  return unit(e.L, e.M, e.T);
}

double SIScale::unit(double L, double M, double T) const {
  return std::pow(radius_m, L) * std::pow(mass_kg(), M) * std::pow(time_unit_s, T);
}

std::string SIScale::si_symbol(Quantity q) {
  return entry(q).symbol;
}

} // namespace enduring::units
