// Case 01: binary collisions in the full DEM engine against closed forms (README.md).
#include "validation/cases/drivers.hpp"

#include "common/units.hpp"
#include "dem/simulation.hpp"

#include <cmath>
#include <fstream>
#include <functional>
#include <stdexcept>

namespace enduring::validation {

namespace {

struct Collision {
  double duration = 0.0;
  double restitution = 0.0;
  std::vector<double> t, overlap, force; ///< the force history, for the figure
};

/// Normal force and overlap of the one contact, if there is one.
struct Probe : dem::ContactObserver {
  bool any = false;
  double overlap = 0.0, force = 0.0;
  void sample(const dem::ContactSample& c) override {
    any = true;
    overlap = c.overlap;
    force = c.fn_spring + c.fn_dashpot; // unclipped: its zero is where a clipped force ends
  }
};

/// Two spheres (m = R = 1) approach head-on at relative speed v. The contact starts at the
/// known free-flight time; its end (overlap or force reaching zero, by `force_end`) is
/// interpolated linearly between steps; the restitution is the separation speed afterwards,
/// when no force acts.
Collision collide(const dem::ContactConfig& contact, double v, double dt, bool force_end) {
  dem::Config cfg;
  cfg.contact = contact;
  cfg.dt = dt;
  cfg.skin = 0.5;
  dem::System s;
  s.box.length = Vec3::Constant(40.0);
  const double gap = 10.5 * v * dt;
  s.add(Vec3(-1.0 - 0.5 * gap, 0, 0), Vec3(0.5 * v, 0, 0), Vec3::Zero(), 1.0, 1.0);
  s.add(Vec3(1.0 + 0.5 * gap, 0, 0), Vec3(-0.5 * v, 0, 0), Vec3::Zero(), 1.0, 1.0);
  dem::Simulation sim(cfg, std::move(s));
  const double t_start = gap / v;
  Collision c;
  double prev_t = 0.0, prev_value = 0.0;
  bool started = false;
  for (long n = 0; n < 100000000L; ++n) {
    sim.step();
    Probe p;
    sim.sample_contacts(p);
    const double value = !p.any ? -1.0 : force_end ? p.force : p.overlap;
    if (p.any) {
      started = true;
      c.t.push_back(sim.time() - t_start);
      c.overlap.push_back(p.overlap);
      c.force.push_back(p.force);
    }
    if (started && (!p.any || value <= 0.0)) {
      // Linear interpolation of the zero crossing; without a contact the overlap is
      // extrapolated from the free separation (overlap falls at the separation speed).
      double end;
      if (!p.any) {
        const Vec3 du = sim.system().velocity[1] - sim.system().velocity[0];
        const double r = (sim.system().position[1] - sim.system().position[0]).norm();
        end = sim.time() - (r - 2.0) / du.x();
      } else {
        end = prev_t + dt * prev_value / (prev_value - value);
      }
      c.duration = end - t_start;
      break;
    }
    prev_t = sim.time();
    prev_value = value;
  }
  if (!started)
    throw std::runtime_error("the spheres never touched");
  // Let the contact finish (tension forbidden: overlap persists without force), then measure.
  while (true) {
    Probe p;
    sim.sample_contacts(p);
    if (!p.any)
      break;
    sim.step();
  }
  const Vec3 du = sim.system().velocity[1] - sim.system().velocity[0];
  c.restitution = du.x() / v;
  return c;
}

void write_history(const std::string& file,
                   const std::vector<std::pair<std::string, Collision>>& all) {
  std::ofstream o(file);
  o << "case,t,overlap,force\n";
  for (const auto& [name, c] : all)
    for (std::size_t k = 0; k < c.t.size(); k += std::max<std::size_t>(1, c.t.size() / 400))
      o << name << ',' << c.t[k] << ',' << c.overlap[k] << ',' << c.force[k] << '\n';
}

} // namespace

CaseOutput run_binary_collision(const CaseContext& ctx) {
  CaseOutput out;
  dem::ContactConfig linear; // the paper's defaults: K_n = 2e5, R_e = 20.04, mu = 0.3
  const double m_eff = 0.5;
  const double wd = std::sqrt(linear.kn / m_eff - std::pow(linear.damping / (2 * m_eff), 2));
  const double tc = units::pi / wd;
  const double dt = tc / 2000.0;
  std::vector<std::pair<std::string, Collision>> all;

  const Collision a = collide(linear, 0.2, dt, false);
  out.values["t_c_linear"] = {a.duration, 0};
  out.values["e_linear"] = {a.restitution, 0};
  all.emplace_back("linear", a);

  dem::ContactConfig no_tension = linear;
  no_tension.forbid_tension = true;
  const Collision b = collide(no_tension, 0.2, dt, true);
  out.values["t_c_linear_notension"] = {b.duration, 0};
  out.values["e_linear_notension"] = {b.restitution, 0};
  all.emplace_back("linear_notension", b);

  dem::ContactConfig hertz = linear;
  hertz.exponent = 1.5;
  hertz.damping = 0.0;
  const Collision c = collide(hertz, 0.2, dt, false);
  out.values["t_c_hertz_undamped"] = {c.duration, 0};
  out.values["e_hertz_undamped"] = {c.restitution, 0};
  all.emplace_back("hertz_undamped", c);

  hertz.damping = linear.damping;
  const Collision d = collide(hertz, 0.2, dt, false);
  out.values["t_c_hertz_damped"] = {d.duration, 0};
  out.values["e_hertz_damped"] = {d.restitution, 0};
  all.emplace_back("hertz_damped", d);

  // The paper's figures, as information: its rounded t_c and stated e_n, and its Hertz estimate.
  out.values["paper_t_c_linear_rounded"] = {5.0e-3, 0};
  out.values["paper_e_n_stated"] = {0.902, 0};
  out.values["paper_t_c_hertz_estimate"] = {2.3e-2, 0};
  out.values["difference_e_linear_vs_paper"] = {a.restitution - 0.902, 0};
  out.values["ratio_t_c_hertz_damped_vs_paper_estimate"] = {d.duration / 2.3e-2, 0};
  out.notes.push_back("Time step t_c/2000 = " + std::to_string(dt) +
                      "; all four collisions run in the full DEM engine (dem::Simulation).");
  write_history((ctx.work_dir / "collisions.csv").string(), all);
  return out;
}

} // namespace enduring::validation
