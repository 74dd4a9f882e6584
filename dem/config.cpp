#include "dem/config.hpp"

#include "common/error.hpp"

#include <cmath>
#include <sstream>
#include <string>

namespace enduring::dem {

namespace {

std::string str(double v) {
  std::ostringstream s;
  s.precision(17);
  s << v;
  return s.str();
}

void require(bool ok, const char* key, double value, const char* allowed) {
  if (!ok)
    throw InputError(key, str(value), allowed);
}

} // namespace

void Config::validate() const {
  require(contact.kn > 0.0, "Contact/Normal stiffness K_n", contact.kn, "a positive number");
  require(contact.exponent == 1.0 || contact.exponent == 1.5, "Contact/Normal exponent p",
          contact.exponent, "1 (linear) or 1.5 (Hertz)");
  require(contact.damping >= 0.0, "Contact/Normal damping R_e", contact.damping, "a number >= 0");
  require(contact.kt_ratio > 0.0, "Contact/Tangential stiffness ratio", contact.kt_ratio,
          "a positive number (K_t = ratio K_n / R_pair)");
  require(contact.mu >= 0.0, "Contact/Friction coefficient", contact.mu, "a number >= 0");
  require(contact.tangential_damping >= 0.0, "Contact/Tangential damping",
          contact.tangential_damping, "a number >= 0");
  require(contact.dashpot_sign == 1.0 || contact.dashpot_sign == -1.0,
          "Negative control/Flip dashpot sign", contact.dashpot_sign, "+1 (Eq. 8) or -1");
  require(dt > 0.0, "Numerics/Time step", dt, "a positive number");
  require(skin > 0.0, "Numerics/Verlet skin", skin, "a positive number");
  require(std::isfinite(initial_strain), "Shear/Initial strain", initial_strain, "a finite number");
  if (barostat.enabled) {
    require(std::isfinite(barostat.target_szz) && barostat.target_szz < 0.0,
            "Barostat/Target normal stress", barostat.target_szz,
            "a negative number (compressive sigma_zz, tension-positive convention)");
    require(std::isfinite(barostat.relaxation_time) && barostat.relaxation_time > 0.0,
            "Barostat/Relaxation time", barostat.relaxation_time, "a positive number");
  }
  require(threads >= 1 && threads <= 1024, "Numerics/Threads", threads, "an integer in [1, 1024]");
}

} // namespace enduring::dem
