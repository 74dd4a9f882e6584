#include "coupling/law_prm.hpp"

#include "common/text.hpp"

#include "common/error.hpp"

#include <cmath>
#include <cstdlib>
#include <sstream>
#include <utility>
#include <vector>

namespace enduring::law {

namespace {

namespace Patterns = params::Patterns;

std::string number(double v) {
  std::ostringstream o;
  o.precision(17);
  o << v;
  return o.str();
}

std::string list(const std::vector<double>& v) {
  std::string s;
  for (std::size_t i = 0; i < v.size(); ++i)
    s += (i ? ", " : "") + number(v[i]);
  return s;
}

/// Symmetric tensor as "xx, yy, zz, yz, xz, xy".
std::vector<double> components(const Mat3& a) {
  return {a(0, 0), a(1, 1), a(2, 2), a(1, 2), a(0, 2), a(0, 1)};
}

Mat3 tensor(const std::vector<double>& c) {
  Mat3 a;
  a << c[0], c[5], c[4], c[5], c[1], c[3], c[4], c[3], c[2];
  return a;
}

std::vector<double> parse_list(const std::string& text, const std::string& key) {
  return parse_number_list(text, key, "a comma-separated list of finite numbers");
}

/// "isotropic" or one group of `width` numbers per bin, groups separated by ';'.
std::vector<std::vector<double>> parse_groups(const std::string& text, const std::string& key,
                                              std::size_t width) {
  std::vector<std::vector<double>> groups;
  std::stringstream ss(text);
  std::string group;
  while (std::getline(ss, group, ';')) {
    auto g = parse_list(group, key);
    if (g.size() != width)
      throw InputError(key, text,
                       "'isotropic' or groups of " + std::to_string(width) +
                           " numbers, one group per bin, separated by ';'");
    groups.push_back(std::move(g));
  }
  return groups;
}

bool is_isotropic(const std::vector<Fabric>& f) {
  for (const Fabric& x : f)
    if (!(x == Fabric{}))
      return false;
  return true;
}

struct Entry {
  std::string section, key, value;
};

std::vector<Entry> entries(const Parameters& p) {
  std::string nn, nnnn;
  if (is_isotropic(p.fabric)) {
    nn = nnnn = "isotropic";
  } else {
    for (std::size_t k = 0; k < p.fabric.size(); ++k) {
      nn += (k ? "; " : "") + list(components(p.fabric[k].nn));
      nnnn += (k ? "; " : "") +
              list(std::vector<double>(p.fabric[k].nnnn.begin(), p.fabric[k].nnnn.end()));
    }
  }
  return {
      {"Age partition", "Edges", list(p.partition.interior_edges())},
      {"Age partition", "Long age bins", std::to_string(p.long_bins)},
      {"Breakage", "Population rates", list(p.population_rate)},
      {"Breakage", "Stress rates", list(p.stress_rate)},
      {"Breakage", "Population rate slopes", list(p.population_rate_slope)},
      {"Breakage", "Stress rate slopes", list(p.stress_rate_slope)},
      {"Breakage", "Slope limit rate", number(p.slope_limit_rate)},
      {"Breakage", "Unloading per strain", list(p.unloading_per_strain)},
      {"Breakage", "Long-age Weissenberg number", number(p.c_s)},
      {"Breakage", "Long-age stress Weissenberg number", p.c_S > 0.0 ? number(p.c_S) : "c_s"},
      {"Breakage", "Minimum shear rate", number(p.shear_rate_min)},
      {"Breakage", "Perturbation population coefficient", number(p.c_p)},
      {"Breakage", "Perturbation force coefficient", number(p.c_f)},
      {"Loading", "Stiffness model", to_string(p.stiffness)},
      {"Loading", "Stiffness scales", list(p.stiffness_scale)},
      {"Loading", "Stiffness scales fast", list(p.stiffness_scale_fast)},
      {"Loading", "Stiffness node rates",
       p.stiffness_scale_fast.empty()
           ? std::string()
           : list(std::vector<double>{p.stiffness_rate_slow, p.stiffness_rate_fast})},
      {"Loading", "Stiffness strain rate", number(p.stiffness_strain_rate)},
      {"Loading", "Tangential stiffness ratio", number(p.tangential_ratio)},
      {"Loading", "Collisional pressure rates", list(p.pressure_rate)},
      {"Loading", "Contact viscosity", number(p.viscosity)},
      {"Loading", "Fabric nn", nn},
      {"Loading", "Fabric nnnn", nnnn},
      {"Formation", "Rate at rest", number(p.formation_rest)},
      {"Formation", "Rate coefficient", number(p.formation_coefficient)},
      {"Formation", "Rate exponent", number(p.formation_exponent)},
      {"Formation", "Quasi-static rate", number(p.formation_quasistatic_rate)},
      {"Formation", "Onset stress", list(components(p.onset_stress))},
      {"Integration", "Objective rate", to_string(p.objective_rate)},
      {"Integration", "Tension clamp", p.tension_clamp ? "true" : "false"},
      {"Integration", "Cut at bin edges", p.cut_at_edges ? "true" : "false"},
      {"Integration", "Maximum cohorts", std::to_string(p.max_cohorts)},
  };
}

} // namespace

void declare(params::Registry& r) {
  const auto defaults = entries(Parameters::example());
  auto value = [&](const std::string& key) {
    for (const Entry& e : defaults)
      if (e.key == key)
        return e.value;
    throw std::logic_error("no default for " + key);
  };
  const Patterns::List rates(Patterns::Double(0.0), 0, 1000, ",");
  r.enter("Age partition");
  r.declare(
      "Edges", value("Edges"), Patterns::List(Patterns::Double(0.0), 0, 1000, ","),
      "Interior age-bin edges a_1 < a_2 < ... [time]; bins are [0, a_1), ..., [a_last, inf).");
  r.declare("Long age bins", value("Long age bins"), Patterns::Integer(0),
            "How many of the last bins hold long ages: their rates follow tau gamma_dot_eq = "
            "c_s (Eq. 23) and, under perturbation, c_p/a and c_f/a (Eqs. 24-25).");
  r.leave();
  r.enter("Breakage");
  r.declare("Population rates", value("Population rates"), rates,
            "1/tau_g,k of each short bin [1/time], the measured age-dependent breakage rates.");
  r.declare("Stress rates", value("Stress rates"), rates,
            "1/tau_S,k of each short bin [1/time], the measured stress-loss rates.");
  const Patterns::List slopes(Patterns::Double(), 0, 1000, ",");
  r.declare("Population rate slopes", value("Population rate slopes"), slopes,
            "r1_g,k, one per short bin or empty (none) [-]: the population rate of short bin k "
            "at gamma_dot_eq is max(0, r0 + r1 gamma_dot_eq), r0 its Population rate.");
  r.declare("Stress rate slopes", value("Stress rate slopes"), slopes,
            "r1_S,k, one per short bin or empty (none) [-]: the stress rate of short bin k at "
            "gamma_dot_eq is max(0, r0 + r1 gamma_dot_eq), r0 its Stress rate.");
  r.declare("Slope limit rate", value("Slope limit rate"), Patterns::Double(0.0),
            "gamma_s [1/time]: a negative slope acts up to gamma_dot_eq = gamma_s only (the rate "
            "stays at its value there above it); 0: no limit.");
  r.declare("Unloading per strain", value("Unloading per strain"),
            Patterns::List(Patterns::Double(0.0), 0, 1000, ","),
            "U_j, empty (none; files without this key) or one per bin [-], with Stiffness strain "
            "rate > 0: a cohort whose stiffness age is in bin j loses stress at U_j "
            "gamma_dot_eq on top of its age bin's stress rate (docs/theory.md 3.3d).");
  r.declare("Long-age Weissenberg number", value("Long-age Weissenberg number"),
            Patterns::Double(0.0), "c_s of Eq. 23, tau gamma_dot_eq = c_s [-], > 0.");
  r.declare("Long-age stress Weissenberg number", value("Long-age stress Weissenberg number"),
            Patterns::Anything(),
            "c_S: the long bins lose stress at gamma_dot_eq/c_S (population: gamma_dot_eq/c_s); "
            "'c_s' (the same rate as the population, Eq. 23) or a number > 0 [-].");
  r.declare("Minimum shear rate", value("Minimum shear rate"), Patterns::Double(0.0),
            "gamma_dot_min in gamma_dot_eq = sqrt(2 D:D + gamma_dot_min^2) [1/time].");
  r.declare("Perturbation population coefficient", value("Perturbation population coefficient"),
            Patterns::Double(0.0), "c_p of Eq. 24: 1/tau_g = c_p/a under perturbation [-].");
  r.declare("Perturbation force coefficient", value("Perturbation force coefficient"),
            Patterns::Double(), "c_f of Eq. 25 [-]; c_l = c_p - c_f >= 0 is Eq. 28's exponent.");
  r.leave();
  r.enter("Loading");
  r.declare("Stiffness model", value("Stiffness model"), Patterns::Selection("isotropic|fabric"),
            "isotropic: G_k = 2 g_k I_sym per contact; fabric: g_k [N4 + alpha (sym(D A) - "
            "N4)] from the bin's fabric A = <n n>, N4 = <n n n n>.");
  r.declare("Stiffness scales", value("Stiffness scales"), rates,
            "g_k, one per bin [stress * volume per contact]: the calibrated stiffness scale "
            "(with Stiffness scales fast: at and below the slow node rate).");
  r.declare("Stiffness scales fast", value("Stiffness scales fast"),
            Patterns::List(Patterns::Double(0.0), 0, 1000, ","),
            "empty (rate-independent stiffness) or one g_k per bin at and above the fast node "
            "rate; between the nodes g_k is linear in ln gamma_dot_eq (docs/theory.md 3.3b).");
  r.declare("Stiffness node rates", value("Stiffness node rates"),
            Patterns::List(Patterns::Double(0.0), 0, 2, ","),
            "empty, or 'slow, fast' [1/time] with Stiffness scales fast: the shear rates "
            "gamma_dot_eq of the two nodes, 0 < slow < fast.");
  r.declare("Stiffness strain rate", value("Stiffness strain rate"), Patterns::Double(0.0),
            "gamma_r [1/time]: 0 (files without this key), a cohort's stiffness map is its age "
            "bin's; > 0, that of its stiffness age e/gamma_r, e = int gamma_dot_eq dt the strain "
            "since its contacts formed (docs/theory.md 3.3c). Not with Stiffness scales fast.");
  r.declare("Tangential stiffness ratio", value("Tangential stiffness ratio"),
            Patterns::Double(0.0), "alpha = k_t/k_n of the fabric model [-].");
  r.declare("Collisional pressure rates", value("Collisional pressure rates"),
            Patterns::List(Patterns::Double(0.0), 0, 1000, ","),
            "q_k, empty (none) or one per bin [stress * volume per contact]: a contact of bin k "
            "gains the isotropic stress -q_k gamma_dot_eq I per unit time (collisions).");
  r.declare("Contact viscosity", value("Contact viscosity"), Patterns::Double(0.0),
            "eta >= 0 [stress * volume * time per contact]: Kelvin-Voigt dashpots in parallel "
            "with every contact's springs; a cohort of n contacts in bin k carries the viscous "
            "stress n eta E_k : D (E_k the bin's stiffness map at unit scale), not history. 0: "
            "none (files without this key).");
  r.declare("Fabric nn", value("Fabric nn"), Patterns::Anything(),
            "'isotropic' or, per bin, <n n> as xx, yy, zz, yz, xz, xy in the flow frame (x flow, "
            "y vorticity, z gradient); bins separated by ';'.");
  r.declare("Fabric nnnn", value("Fabric nnnn"), Patterns::Anything(),
            "'isotropic' or, per bin, the 15 components xxxx yyyy zzzz xxyy xxzz yyzz xxxy "
            "xxxz xyyy yyyz xzzz yzzz xxyz xyyz xyzz of <n n n n> (comma-separated); bins "
            "separated by ';'.");
  r.leave();
  r.enter("Formation");
  r.declare("Rate at rest", value("Rate at rest"), Patterns::Double(0.0),
            "nu_0 of nu = nu_0 + nu_1 gamma_dot_eq^beta [contacts per volume per time].");
  r.declare("Rate coefficient", value("Rate coefficient"), Patterns::Double(0.0), "nu_1.");
  r.declare("Rate exponent", value("Rate exponent"), Patterns::Double(0.0), "beta > 0 [-].");
  r.declare("Quasi-static rate", value("Quasi-static rate"), Patterns::Double(0.0),
            "gamma_q >= 0 [1/time]: below it nu = nu_0 + nu_1 gamma_q^beta gamma_dot_eq / gamma_q "
            "(a constant rate per unit strain, the quasi-static limit). 0: the power law at every "
            "rate (files without this key).");
  r.declare("Onset stress", value("Onset stress"), Patterns::List(Patterns::Double(), 6, 6, ","),
            "Onset (dashpot) stress per new contact per unit gamma_dot_eq, xx, yy, zz, yz, xz, "
            "xy in the flow frame [stress * volume * time]; must be compressive.");
  r.leave();
  r.enter("Integration");
  r.declare("Objective rate", value("Objective rate"), Patterns::Selection("jaumann|green-naghdi"),
            "Objective stress rate: Jaumann (Eqs. 19-22) or Green-Naghdi (for comparison).");
  r.declare("Tension clamp", value("Tension clamp"), Patterns::Bool(),
            "Project every cohort's stress onto the compressive cone (no tensile normal stress "
            "along any contact direction).");
  r.declare("Cut at bin edges", value("Cut at bin edges"), Patterns::Bool(),
            "Cut every cohort at the age-bin edges it reaches in a step, so that no merged "
            "cohort switches its stiffness and rates at once (docs/theory.md 3.7): a steady "
            "instantaneous stiffness and exact steady populations, at about 3x the cost of a "
            "step in steady shear.");
  r.declare("Maximum cohorts", value("Maximum cohorts"), Patterns::Integer(2, 100000),
            "Capacity of the cohort list; beyond it neighbours closest in log age merge.");
  r.leave();
}

Parameters read(const params::Registry& r, const std::string& prefix) {
  const std::string base = prefix.empty() ? "" : prefix + "/";
  auto get = [&](const std::string& path) { return r.get(base + path); };
  auto real = [&](const std::string& path) { return r.get_double(base + path); };
  Parameters p;
  p.partition = AgePartition::parse(get("Age partition/Edges"), "Age partition/Edges");
  p.long_bins = static_cast<std::size_t>(r.get_integer(base + "Age partition/Long age bins"));
  p.population_rate = parse_list(get("Breakage/Population rates"), "Breakage/Population rates");
  p.stress_rate = parse_list(get("Breakage/Stress rates"), "Breakage/Stress rates");
  p.slope_limit_rate = r.get_double(base + "Breakage/Slope limit rate");
  for (auto [key, slope] : {std::pair{"Breakage/Population rate slopes", &p.population_rate_slope},
                            std::pair{"Breakage/Stress rate slopes", &p.stress_rate_slope},
                            std::pair{"Breakage/Unloading per strain", &p.unloading_per_strain}}) {
    const std::string v = get(key);
    if (v.find_first_not_of(" \t") != std::string::npos)
      *slope = parse_list(v, key);
  }
  p.c_s = real("Breakage/Long-age Weissenberg number");
  {
    const std::string key = "Breakage/Long-age stress Weissenberg number", v = get(key);
    if (v != "c_s") {
      char* end = nullptr;
      p.c_S = std::strtod(v.c_str(), &end);
      if (v.empty() || *end != '\0' || !std::isfinite(p.c_S) || !(p.c_S > 0.0))
        throw InputError(key, v, "'c_s' or a finite number > 0");
    }
  }
  p.shear_rate_min = real("Breakage/Minimum shear rate");
  p.c_p = real("Breakage/Perturbation population coefficient");
  p.c_f = real("Breakage/Perturbation force coefficient");
  p.stiffness = stiffness_model_from_string(get("Loading/Stiffness model"));
  p.stiffness_scale = parse_list(get("Loading/Stiffness scales"), "Loading/Stiffness scales");
  {
    const std::string v = get("Loading/Stiffness scales fast"),
                      rates = get("Loading/Stiffness node rates");
    const bool has_scales = v.find_first_not_of(" \t") != std::string::npos,
               has_rates = rates.find_first_not_of(" \t") != std::string::npos;
    if (has_scales != has_rates)
      throw InputError("Loading/Stiffness node rates", rates,
                       "'slow, fast' exactly when Stiffness scales fast is given");
    if (has_scales) {
      p.stiffness_scale_fast = parse_list(v, "Loading/Stiffness scales fast");
      const std::vector<double> nodes = parse_list(rates, "Loading/Stiffness node rates");
      if (nodes.size() != 2)
        throw InputError("Loading/Stiffness node rates", rates, "two rates 'slow, fast'");
      p.stiffness_rate_slow = nodes[0];
      p.stiffness_rate_fast = nodes[1];
    }
  }
  p.stiffness_strain_rate = real("Loading/Stiffness strain rate");
  p.tangential_ratio = real("Loading/Tangential stiffness ratio");
  p.viscosity = real("Loading/Contact viscosity");
  {
    const std::string v = get("Loading/Collisional pressure rates");
    if (v.find_first_not_of(" \t") != std::string::npos)
      p.pressure_rate = parse_list(v, "Loading/Collisional pressure rates");
  }
  const std::string nn = get("Loading/Fabric nn"), nnnn = get("Loading/Fabric nnnn");
  if ((nn == "isotropic") != (nnnn == "isotropic"))
    throw InputError("Loading/Fabric nnnn", nnnn,
                     "'isotropic' exactly when Fabric nn is 'isotropic'");
  if (nn == "isotropic") {
    p.fabric.assign(p.bins(), Fabric{});
  } else {
    const auto a = parse_groups(nn, "Loading/Fabric nn", 6);
    const auto b = parse_groups(nnnn, "Loading/Fabric nnnn", 15);
    if (a.size() != p.bins() || b.size() != p.bins())
      throw InputError("Loading/Fabric nn", nn,
                       "one group per bin in both Fabric nn and Fabric nnnn (" +
                           std::to_string(p.bins()) + " bins)");
    p.fabric.resize(p.bins());
    for (std::size_t k = 0; k < p.bins(); ++k) {
      p.fabric[k].nn = tensor(a[k]);
      std::copy(b[k].begin(), b[k].end(), p.fabric[k].nnnn.begin());
    }
  }
  p.formation_rest = real("Formation/Rate at rest");
  p.formation_coefficient = real("Formation/Rate coefficient");
  p.formation_exponent = real("Formation/Rate exponent");
  p.formation_quasistatic_rate = real("Formation/Quasi-static rate");
  p.onset_stress = tensor(parse_list(get("Formation/Onset stress"), "Formation/Onset stress"));
  p.objective_rate = objective_rate_from_string(get("Integration/Objective rate"));
  p.tension_clamp = r.get_bool(base + "Integration/Tension clamp");
  p.cut_at_edges = r.get_bool(base + "Integration/Cut at bin edges");
  p.max_cohorts = static_cast<std::size_t>(r.get_integer(base + "Integration/Maximum cohorts"));
  p.validate();
  return p;
}

Parameters read_file(const std::string& path) {
  params::Registry r;
  declare(r);
  r.parse_file(path);
  return read(r);
}

std::string to_prm(const Parameters& p) {
  std::ostringstream o;
  o << "# law.prm: the age-spectrum law (docs/theory.md). Units: nondimensional (m = R = 1).\n";
  std::string section;
  for (const Entry& e : entries(p)) {
    if (e.section != section) {
      if (!section.empty())
        o << "end\n";
      o << "subsection " << e.section << "\n";
      section = e.section;
    }
    o << "  set " << e.key << " = " << e.value << "\n";
  }
  o << "end\n";
  return o.str();
}

} // namespace enduring::law
