// `enduring fit RUN.h5 [RUN.h5 ...] -o LAW.prm [options]` (issue 5; docs/theory.md
// "Calibration"): calibrates the age-spectrum law from DEM run files, writes LAW.prm (as
// LAW.prm.part, renamed when complete) and prints the fit report.
// Options: --long-age A, --stiffness isotropic|fabric, --objective-rate jaumann|green-naghdi,
// --tangential-ratio X, --c-p X, --c-f X, --min-shear-rate X, --stress-rate measured|population,
// --unloading fit|none, --stress-weissenberg fit|c_s, --collisional-pressure fit|none,
// --check RUN.h5 (a held-out run: the
// calibrated law's prediction against it), --oscillation RUN.h5 (repeatable: an oscillatory run
// whose lock-in moduli G', G'' fix the stiffness scales, docs/theory.md 10.6),
// --oscillation-rate X (the steady shear rate the oscillations start from; default their rate
// amplitude), --oscillation-loss check|fit (G'' a check, the default, or fitted too),
// --perturbed RUN.h5 (a run that stops and kicks, with age statistics over the kicks: c_p from
// its breakage rates, Eq. 24, and c_f = c_p - c_l from its stress decay, Eq. 28; docs/theory.md
// 10.8), --perturbed-min-age A (the youngest age of the hazard fit, default 1), --viscosity
// fit|none (the contact dashpots' viscosity, 3.3a; default fit, with G'' fitted too unless
// --oscillation-loss check is given), --quasi-static-formation on|off (default on: below the
// slowest run a constant formation per unit strain, docs/theory.md 3.4), --short-rates
// linear|constant (default linear: short-age rates r0 + r1 gamma_dot_eq across the runs,
// docs/theory.md 10.1), --slope-limit fastest|none (default none: a falling short rate is
// extrapolated linearly beyond the fastest run, clamped at 0), --stiffness-rates
// interpolated|constant (default constant; interpolated: stiffness scales at the slowest and
// fastest run, linear in ln gamma_dot_eq between them, docs/theory.md 3.3b), --run-scatter
// replicates|none|X (a relative error common to each run's spectrum: from runs at equal shear
// rates, none (the default), or X; docs/theory.md 10.9), --stiffness-age time|strain|RATE
// (default time; strain: the stiffness maps per bin of the strain since a contact formed, the
// bins at the geometric mean of the runs' rates or at RATE, docs/theory.md 3.3c),
// --unloading-age time|strain (default time: the unloading slopes u1_k in gamma_dot_eq per age
// bin; strain: an unloading per unit strain U_j per stiffness bin, with --stiffness-age strain or
// RATE, docs/theory.md 3.3d), --flow-curve monotone|free (default monotone: the steady flow
// curve held non-decreasing over the reported rates, docs/theory.md 10.7),
// --flow-curve-min-slope S (the floor on d ln sigma_xz / d ln gamma_dot there, default 0),
// --quiet.
#include "common/error.hpp"
#include "common/hdf5.hpp"
#include "coupling/fit.hpp"
#include "coupling/law_prm.hpp"
#include "coupling/perturbed.hpp"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>

namespace enduring::law {

namespace {

double number(const std::string& key, const std::string& text) {
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(text.c_str(), &end);
  if (text.empty() || *end != '\0' || errno != 0 || !std::isfinite(v))
    throw InputError(key, text, "a finite number");
  return v;
}

} // namespace

int fit_main(const std::vector<std::string>& args) {
  try {
    std::vector<std::string> files, checks, oscillations;
    double oscillation_rate = 0.0, perturbed_min_age = 1.0;
    std::string perturbed;
    bool c_p_given = false, c_f_given = false;
    std::string output;
    CalibrationOptions o;
    o.fit_viscosity = true;       // the contact dashpots (theory.md 3.3a) unless --viscosity none
    o.monotone_flow_curve = true; // a law a Couette cell can use (theory.md 10.7)
    bool loss_given = false;
    bool quiet = false;
    for (std::size_t i = 0; i < args.size(); ++i) {
      const std::string& a = args[i];
      auto value = [&]() -> const std::string& {
        if (i + 1 >= args.size())
          throw InputError(a, "", "needs a value (enduring fit --help)");
        return args[++i];
      };
      // A two-way option: true for `yes`, false for `no`, anything else one line naming both.
      auto either = [&](const std::string& yes, const std::string& no) {
        const std::string v = value();
        if (v != yes && v != no)
          throw InputError(a, v, yes + " or " + no);
        return v == yes;
      };
      if (a == "-o")
        output = value();
      else if (a == "--long-age") {
        o.long_age = number(a, value());
        if (!(o.long_age > 0.0))
          throw InputError(a, args[i], "an age > 0");
      } else if (a == "--stiffness")
        o.stiffness = stiffness_model_from_string(value());
      else if (a == "--objective-rate")
        o.objective_rate = objective_rate_from_string(value());
      else if (a == "--tangential-ratio") {
        o.tangential_ratio = number(a, value());
        if (!(o.tangential_ratio >= 0.0))
          throw InputError(a, args[i], "a number >= 0");
      } else if (a == "--c-p") {
        o.c_p = number(a, value());
        c_p_given = true;
      } else if (a == "--c-f") {
        o.c_f = number(a, value());
        c_f_given = true;
      } else if (a == "--perturbed")
        perturbed = value();
      else if (a == "--perturbed-min-age") {
        perturbed_min_age = number(a, value());
        if (!(perturbed_min_age > 0.0))
          throw InputError(a, args[i], "an age > 0");
      } else if (a == "--min-shear-rate")
        o.shear_rate_min = number(a, value());
      else if (a == "--stress-rate")
        o.stress_rate_from_population = !either("measured", "population");
      else if (a == "--unloading") {
        o.fit_unloading = either("fit", "none");
      } else if (a == "--stress-weissenberg") {
        o.fit_stress_weissenberg = either("fit", "c_s");
      } else if (a == "--collisional-pressure") {
        o.fit_pressure = either("fit", "none");
      } else if (a == "--check")
        checks.push_back(value());
      else if (a == "--oscillation")
        oscillations.push_back(value());
      else if (a == "--oscillation-loss") {
        o.fit_loss_modulus = either("fit", "check");
        loss_given = true;
      } else if (a == "--oscillation-rate") {
        oscillation_rate = number(a, value());
        if (!(oscillation_rate > 0.0))
          throw InputError(a, args[i], "a shear rate > 0");
      } else if (a == "--viscosity") {
        o.fit_viscosity = either("fit", "none");
      } else if (a == "--quasi-static-formation") {
        o.quasistatic_formation = either("on", "off");
      } else if (a == "--short-rates") {
        o.short_rate_slopes = either("linear", "constant");
      } else if (a == "--slope-limit") {
        o.slope_limit_at_fastest = either("fastest", "none");
      } else if (a == "--flow-curve") {
        o.monotone_flow_curve = either("monotone", "free");
      } else if (a == "--flow-curve-min-slope") {
        o.flow_curve_min_slope = number(a, value());
        if (!(o.flow_curve_min_slope >= 0.0 && o.flow_curve_min_slope < 1.0))
          throw InputError(a, args[i], "a slope d ln sigma_xz / d ln gamma_dot in [0, 1)");
      } else if (a == "--run-scatter") {
        const std::string v = value();
        if (v == "replicates")
          o.run_scatter = -1.0;
        else if (v == "none")
          o.run_scatter = 0.0;
        else {
          char* end = nullptr;
          o.run_scatter = std::strtod(v.c_str(), &end);
          if (v.empty() || *end != '\0' || !(o.run_scatter > 0.0 && o.run_scatter < 10.0))
            throw InputError(a, v, "'replicates', 'none' or a relative error in (0, 10)");
        }
      } else if (a == "--stiffness-rates") {
        o.rate_dependent_stiffness = either("interpolated", "constant");
      } else if (a == "--stiffness-age") {
        const std::string v = value();
        if (v == "time")
          o.stiffness_strain_rate = 0.0;
        else if (v == "strain")
          o.stiffness_strain_rate = -1.0;
        else {
          char* end = nullptr;
          o.stiffness_strain_rate = std::strtod(v.c_str(), &end);
          if (v.empty() || *end != '\0' || !(o.stiffness_strain_rate > 0.0) ||
              !std::isfinite(o.stiffness_strain_rate))
            throw InputError(a, v, "'time', 'strain' or a reference shear rate > 0");
        }
      } else if (a == "--unloading-age") {
        o.strain_unloading = either("strain", "time");
      } else if (a == "--quiet")
        quiet = true;
      else if (!a.empty() && a[0] == '-')
        throw InputError(a, "", "an option of enduring fit (enduring fit --help)");
      else
        files.push_back(a);
    }
    // With the contact viscosity fitted, G'' is a datum by default: at high frequency it is the
    // dashpots' i w eta_eff (docs/theory.md 10.6).
    if (!loss_given)
      o.fit_loss_modulus = o.fit_viscosity;
    if (files.empty() || output.empty())
      throw InputError("usage: enduring fit RUN.h5 [RUN.h5 ...] -o LAW.prm [options]");
    if (!perturbed.empty() && (c_p_given || c_f_given))
      throw InputError(c_p_given ? "--c-p" : "--c-f", "given with --perturbed",
                       "either --perturbed RUN.h5 (measured) or --c-p/--c-f (passed through)");
    std::vector<CalibrationRun> runs;
    for (const auto& f : files)
      runs.push_back(read_calibration_run(f));
    for (const auto& f : oscillations)
      o.oscillations.push_back(read_oscillation_run(f, oscillation_rate));
    std::string perturbed_report;
    if (!perturbed.empty()) {
      const PerturbedRest r = read_perturbed_rest(perturbed, perturbed_min_age);
      o.c_p = r.hazard.c_p;
      o.c_f = r.c_f;
      o.c_p_source = perturbed_rest_summary(r, perturbed);
      perturbed_report = perturbed_rest_report(r);
    }
    const Calibration c = calibrate(runs, o);
    const std::string text = calibrated_prm(c);
    // The file must read back to the calibrated parameters (never write a law.prm that
    // `enduring point` would refuse).
    {
      params::Registry r;
      declare(r);
      r.parse_string(text);
      read(r);
    }
    const std::string part = output + ".part";
    {
      std::ofstream out(part);
      out << text;
      out.close();
      if (!out)
        throw InputError("-o", output, "a writable path (" + part + " could not be written)");
    }
    if (std::rename(part.c_str(), output.c_str()) != 0) {
      std::remove(part.c_str());
      throw InputError("-o", output, "a writable path (renaming " + part + " failed)");
    }
    if (!quiet)
      std::cout << c.report << perturbed_report << "  wrote " << output << "\n";
    for (const auto& f : checks) {
      const HeldOutCheck h = check_held_out(c, read_calibration_run(f));
      if (!quiet)
        std::cout << h.report;
    }
  } catch (const InputError& e) {
    std::cerr << "enduring fit: " << e.what() << "\n";
    return exit_bad_input;
  } catch (const h5::Error& e) {
    std::cerr << "enduring fit: " << e.what() << "\n";
    return exit_bad_input;
  } catch (const std::exception& e) {
    std::cerr << "enduring fit: " << e.what() << "\n";
    return exit_failure;
  }
  return exit_ok;
}

} // namespace enduring::law
