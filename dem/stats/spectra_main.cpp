#include "dem/stats/spectra_main.hpp"

#include "common/error.hpp"
#include "common/hdf5.hpp"
#include "dem/contact_law.hpp"
#include "dem/stats/age_statistics.hpp"
#include "dem/stats/rate_balance.hpp"

#include <cmath>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <limits>
#include <sstream>

namespace enduring::dem::stats {

namespace {

const char* const usage = "usage: enduring spectra RUN.h5 [--csv DATASET]";

/// value +- error with a sensible number of digits.
std::string pm(double v, double e) {
  std::ostringstream s;
  s << std::setprecision(4) << v << " +- " << std::setprecision(2) << e;
  return s.str();
}

std::vector<double> read_or_throw(const h5::Location& f, const std::string& path,
                                  const std::string& file, h5::Shape* shape = nullptr) {
  if (!f.has(path))
    throw InputError("dataset", path, "not in " + file + " (see docs/hdf5.md)");
  return f.read<double>(path, shape);
}

void write_csv(const h5::Location& f, const std::string& path, const std::string& file,
               std::ostream& out) {
  h5::Shape shape;
  const std::vector<double> v = read_or_throw(f, path, file, &shape);
  const std::size_t rows = shape.empty() ? 1 : shape[0];
  const std::size_t cols = rows ? v.size() / rows : 0;
  out << "row";
  for (std::size_t c = 0; c < cols; ++c)
    out << ",c" << c;
  out << '\n' << std::setprecision(17);
  for (std::size_t r = 0; r < rows; ++r) {
    out << r;
    for (std::size_t c = 0; c < cols; ++c)
      out << ',' << v[r * cols + c];
    out << '\n';
  }
}

void summary(const h5::Location& f, const std::string& file, std::ostream& out) {
  const std::string g = "age_statistics";
  if (!f.has(g))
    throw InputError("group", "/" + g, "not in " + file + " (the run had no age statistics)");
  const AgeStatistics a = AgeStatistics::read(f, g);
  const auto get = [&](const std::string& name) { return read_or_throw(f, g + "/" + name, file); };
  const double rate = a.shear_rate();
  out << std::setprecision(4);
  out << "contact-age statistics of " << file << "\n"
      << "  window " << a.window_begin() << " .. " << a.window_end() << ", " << a.sample_instants()
      << " samples, " << a.replicas() << " replica(s), " << a.settings().blocks
      << " blocks, shear rate " << rate << "\n"
      << "  contacts sampled " << get("counts/sampled")[0] << ", breaks " << get("counts/breaks")[0]
      << " (" << get("counts/breaks_with_state")[0] << " with their last stress), formations "
      << get("counts/formed")[0] << "\n";

  const TailFit t = a.tail_fit(), h = a.tail_fit_hazard();
  const int pct = int(std::lround(100 * a.settings().confidence));
  out << "  long-age tail (ages >= " << a.settings().tail_start << "):\n"
      << "    tau_g = " << pm(t.tau, t.error) << ", " << pct << "% interval [" << t.lo << ", "
      << t.hi << "] from " << t.samples << " sampled contacts\n"
      << "    c_s = tau_g gamma_dot (Eq. 23) = " << t.c_s << ", interval [" << t.c_s_lo << ", "
      << t.c_s_hi << "]\n"
      << "    check from the tail hazard: tau = " << pm(h.tau, h.error) << " from " << h.samples
      << " breaks\n";

  // Short-age plateau (Fig. 1): by Eq. 11, P_g(a)/P_g(0) = 1 - F_L(a), known smoothly from the
  // life spans; the plateau ends where it has fallen halfway from 1 to its value at age 1.
  const auto surv = get("eq11_log/predicted"), edges = get("pg_log/edges");
  const double floor_value = surv.back();
  double end = std::numeric_limits<double>::quiet_NaN();
  for (std::size_t i = 0; i < surv.size(); ++i)
    if (surv[i] < 0.5 * (1.0 + floor_value)) {
      end = std::sqrt(edges[i] * edges[i + 1]);
      break;
    }
  out << "  short-age plateau of P_g ends at age " << end << " (P_g/P_g(0) halfway from 1 to "
      << floor_value << ")";
  if (f.has("constants") && f.open_group("constants").has_attr("kn")) {
    const h5::Location c = f.open_group("constants");
    out << "; binary collision time "
        << binary_collision_time(c.attr_double("kn"), c.attr_double("exponent"),
                                 c.attr_double("damping"), rate);
  }
  out << "\n";

  const auto ages = get("stress_older/ages"), fx = get("stress_older/fraction_xz"),
             fxe = get("stress_older/fraction_xz_error"),
             fp = get("stress_older/fraction_pressure"),
             fpe = get("stress_older/fraction_pressure_error");
  for (std::size_t m = 0; m < ages.size(); ++m)
    out << "  stress carried by contacts older than " << ages[m] << ": shear " << pm(fx[m], fxe[m])
        << ", pressure " << pm(fp[m], fpe[m]) << "\n";

  out << "  rates per particle: formation "
      << pm(get("rates/formation")[0], get("rates/formation_error")[0]) << ", breakage "
      << pm(get("rates/breakage")[0], get("rates/breakage_error")[0]) << ", difference "
      << pm(get("rates/difference")[0], get("rates/difference_error")[0]) << "\n";

  if (f.has("series/formation_rate") && f.has("series/breakage_rate")) {
    const RateBalance r =
        rate_balance(f.read<double>("series/time"), f.read<double>("series/formation_rate"),
                     f.read<double>("series/breakage_rate"), a.window_begin(), a.window_end(),
                     a.settings().blocks);
    out << "  from /series (Fig. 7, " << r.rows << " rows): formation - breakage "
        << pm(r.difference.value, r.difference.error) << ", correlation of their fluctuations "
        << pm(r.correlation.value, r.correlation.error) << "\n";
  }

  const auto d = get("eq11_linear/difference"), de = get("eq11_linear/difference_error");
  double chi2 = 0.0;
  std::size_t used = 0;
  for (std::size_t i = 0; i < d.size(); ++i)
    if (std::isfinite(d[i]) && de[i] > 0.0) {
      chi2 += d[i] * d[i] / (de[i] * de[i]);
      ++used;
    }
  out << "  Eq. 11 (integrated): chi^2 = " << chi2 << " over " << used
      << " linear bins; P_g(0) = " << pm(get("eq11/pg0")[0], get("eq11/pg0_error")[0])
      << " vs from the life spans "
      << pm(get("eq11/pg0_predicted")[0], get("eq11/pg0_predicted_error")[0]) << "\n";
}

} // namespace

double binary_collision_time(double kn, double exponent, double damping, double shear_rate) {
  const double mu = 0.5; // reduced mass of two unit masses
  if (exponent == 1.0) {
    const double t = damped_collision_time(kn, mu, damping);
    return t > 0.0 ? t : std::numeric_limits<double>::quiet_NaN(); // overdamped
  }
  // F = K_n Delta^{3/2}: Delta_max = (5 mu v^2 / (4 K_n))^{2/5}, t_c = 2.9432 Delta_max / v.
  const double v = 2.0 * shear_rate;
  return 2.9432 * std::pow(5.0 * mu * v * v / (4.0 * kn), 0.4) / v;
}

int spectra_main(const std::vector<std::string>& args, std::ostream& out) {
  std::string file, csv;
  for (std::size_t i = 0; i < args.size(); ++i) {
    if (args[i] == "--csv") {
      if (i + 1 >= args.size())
        throw InputError("--csv", "", std::string("needs a dataset name; ") + usage);
      csv = args[++i];
    } else if (file.empty() && !args[i].empty() && args[i][0] != '-') {
      file = args[i];
    } else {
      throw InputError("argument", args[i], usage);
    }
  }
  if (file.empty())
    throw InputError("run file", "", usage);
  if (!std::ifstream(file))
    throw InputError("run file", file, "cannot be opened");
  h5::quiet_errors();
  const h5::File f = h5::File::open_read(file);
  if (csv.empty())
    summary(f, file, out);
  else
    write_csv(f, csv[0] == '/' ? csv : "age_statistics/" + csv, file, out);
  return exit_ok;
}

int spectra_main(const std::vector<std::string>& args) {
  return spectra_main(args, std::cout);
}

} // namespace enduring::dem::stats
