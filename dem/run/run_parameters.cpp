#include "dem/run/run_parameters.hpp"

#include "common/error.hpp"
#include "common/text.hpp"
#include "common/units.hpp"
#include "dem/contact_law.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <sstream>

namespace enduring::dem {

namespace P = params::Patterns;

void declare_run_parameters(params::Registry& r) {
  r.enter("Particles");
  r.declare("Preparation", "fcc", P::Selection("fcc|random|state"),
            "Initial state with no contacts at t = 0 (paper Sec. III): an FCC lattice with "
            "random velocities (needs Number = 4 k^3, volume fraction <= 0.7405 and equal "
            "spheres), or random placement grown to the volume fraction counting the actual "
            "sphere volumes (volume fraction <= 0.62; sizes from Radius distribution); or state: "
            "branch from a state an earlier run wrote at one of its Output/State times "
            "(particles, contacts with their ages and springs, strain), its time becoming t = 0; "
            "Number and Volume fraction are then ignored, and the radius keys only set the time "
            "step rule (the state's spheres must not be smaller or lighter than they give).");
  r.declare("State file", "", P::Anything(),
            "Preparation = state: the state file (NAME.stateK.h5), or a comma-separated list of "
            "one per MPI rank (an ensemble branching from states of one pre-shear taken at "
            "different times).");
  r.declare("Number", "4000", P::Integer(2, 50000000), "Number of spheres.");
  r.declare("Volume fraction", "0.6", P::Double(0.01, 0.7405), "Solid volume fraction theta_p.");
  r.declare("Radius", "1", P::Double(1e-12),
            "Sphere radius R (code units: 1): every radius (mono), the mean (uniform) or the "
            "median (lognormal) of the size distribution.");
  r.declare("Radius distribution", "mono", P::Selection("mono|uniform|lognormal"),
            "Sphere sizes (Preparation = random only; fcc needs mono): mono, every radius R; "
            "uniform, radii uniform in [R(1 - s), R(1 + s)]; lognormal, ln(r/R) normal with "
            "standard deviation s (median R), truncated at 3 s. s is Radius spread; the radii "
            "are drawn with Seed + 3. Masses follow a constant density, m = (r/R)^3 m_R with "
            "m_R the mass of a sphere of radius R; moments of inertia 2/5 m r^2. Contacts use "
            "the pair radius 2 R_a R_b/(R_a + R_b) and the reduced mass m_a m_b/(m_a + m_b); "
            "the time step rule uses the stiffest pair the distribution can give.");
  r.declare("Radius spread", "0", P::Double(0, 0.9),
            "s of Radius distribution: the relative half-width (uniform, s <= 0.9) or the "
            "standard deviation of ln r (lognormal, s <= 0.5); must be 0 for mono. 0 gives "
            "equal spheres whatever the distribution.");
  r.declare("Density", "0", P::Double(0),
            "Solid density; 0 gives mass 1 to a sphere of radius 1 (the paper's units).");
  r.declare("Initial velocity", "0.1", P::Double(0),
            "Root-mean-square speed of the random initial (peculiar) velocities (zero mean).");
  r.declare("Seed", "1", P::Integer(0), "Seed of the random number generator.");
  r.leave();

  r.enter("Contact");
  r.declare("Normal model", "linear", P::Selection("linear|hertz"),
            "Eq. 8 with p = 1 (linear spring-dashpot) or p = 3/2 (Hertz).");
  r.declare("Kn", "2e5", P::Double(1e-12), "K_n of Eq. 8 (force units).");
  r.declare("Damping", "20.04", P::Double(0), "R_e of Eq. 8, the normal dashpot resistance.");
  r.declare("Forbid tension", "false", P::Bool(),
            "Clip the normal force at zero (the paper allows tensile dashpot force).");
  r.declare("Kt ratio", "0.2857142857142857", P::Double(0),
            "K_t = ratio K_n / R_pair (project default 2/7; the paper does not state K_t).");
  r.declare("Friction", "0.3", P::Double(0), "Coulomb friction coefficient mu.");
  r.declare("Tangential damping", "0", P::Double(0), "eta_t of the tangential dashpot.");
  r.declare("Expected max overlap", "0.02", P::Double(1e-6, 0.5),
            "Largest expected overlap / R_pair (the pair radius; R for equal spheres), used for "
            "the Hertz collision time that sets the default time step and the dt <= t_c/10 check.");
  r.leave();

  r.enter("Numerics");
  r.declare("Time step", "0", P::Double(0),
            "Time step; 0 selects min(t_c/50, T/200) with t_c the collision time of the stiffest "
            "pair the size distribution can give and T the shortest oscillation period of the "
            "schedule. Must not exceed t_c/10.");
  r.declare("Skin", "0.2", P::Double(0), "Verlet-list skin distance.");
  r.declare("Threads", "1", P::Integer(1, 256),
            "Threads within one box (results are bitwise reproducible for a given count). With "
            "two or more, each thread is bound to its own processor when the process may use "
            "enough of them (ENDURING_THREAD_BIND=0 leaves them unbound).");
  r.leave();

  params::declare_schedule(r, "steady(rate=0.1, duration=10)");

  r.enter("Age statistics");
  r.declare("Enabled", "true", P::Bool(),
            "Accumulate the contact-age statistics (age and life-span distributions, breakage "
            "rates, stress spectrum, direction maps; docs/hdf5.md) over the window.");
  r.declare("Window start", "0", P::Double(0), "Start of the statistics window.");
  r.declare("Window end", "0", P::Double(0),
            "End of the statistics window; 0 means the end of the schedule.");
  r.declare("Sampling interval", "0.01", P::Double(1e-12),
            "Time between samples of all current contacts.");
  r.declare("Blocks", "10", P::Integer(1, 100000),
            "Time blocks of the window for the jackknife standard errors (long against tau_g).");
  r.declare(
      "Tail start", "2", P::Double(0),
      "Age where the exponential long-age tail of P_g is fitted (Eq. 6 with constant tau_g).");
  r.declare("Direction age groups", "0:inf, 0:0.01, 2:3, 4:inf", P::Anything(),
            "Age groups LO:HI of the direction maps [P_d] (Eq. 9, Figs. 3-6).");
  r.declare("Stress ages", "1", P::List(P::Double(0), 0, 1000),
            "Ages a at which the stress carried by contacts older than a is reported (1/gamma_dot "
            "is added).");
  r.declare("Confidence", "0.95", P::Double(0.5, 0.9999), "Confidence level of the intervals.");
  r.declare("Age partition", AgePartition::standard().to_string(), P::Anything(),
            "Interior edges of the age partition (bins [0, a_1, ..., inf)) of the spectrum.");
  r.leave();

  r.enter("Barostat");
  r.declare("Enabled", "false", P::Bool(),
            "Constant normal stress in z instead of constant volume (dilation studies): the box "
            "height follows a first-order barostat, the particles' z rescaled affinely.");
  r.declare("Target normal stress", "-100", P::Double(-1e300, 0),
            "Target sigma_zz, tension positive (a compressive target is negative).");
  r.declare("Relaxation time", "1", P::Double(1e-12),
            "tau_b: the box strains in z at clamp((target - sigma_zz)/|target|, -1, 1)/tau_b.");
  r.leave();

  r.enter("Negative control");
  r.declare("Flip dashpot sign", "false", P::Bool(),
            "Wrong physics on purpose, for tests that must fail: the normal dashpot of Eq. 8 "
            "pushes instead of resisting.");
  r.declare("Drop streaming term", "false", P::Bool(),
            "Wrong physics on purpose, for tests that must fail: contact relative velocities "
            "leave out the streaming difference gamma_dot dz e_x.");
  r.leave();

  r.enter("Output");
  r.declare("File", "run.h5", P::FileName(P::FileName::output),
            "Run file (HDF5). Written as FILE.part and renamed when the run completes.");
  r.declare("Sample interval", "0.01", P::Double(1e-12),
            "Time between samples of the time series.");
  r.declare("Snapshot times", "", P::List(P::Double(0), 0, 100000),
            "Comma-separated times of particle and contact snapshots (HDF5, and VTU if on).");
  r.declare("VTU", "true", P::Bool(), "Write snapshots also as VTU files for ParaView.");
  r.declare("Checkpoint interval", "600", P::Double(0),
            "Wall-clock seconds between checkpoints (0: only on SIGINT/SIGTERM and at the end).");
  r.declare("CSV", "false", P::Bool(), "Also write the time series as FILE.csv.");
  r.declare("State times", "", P::List(P::Double(0), 0, 100000),
            "Times at which to write the engine's state to FILE.stateK.h5 (K = 0, 1, ...), for "
            "later runs to branch from (Particles/Preparation = state).");
  r.leave();
}

double stiffest_collision_time(const ContactConfig& c, double radius, double mass,
                               double max_overlap) {
  const double m_eff = 0.5 * mass;
  // Stiffness K_n/R (linear) or dF/dDelta = 1.5 K_n (Delta/R)^{1/2} / R at the largest overlap.
  const double k = c.exponent == 1.0 ? c.kn / radius : 1.5 * c.kn * std::sqrt(max_overlap) / radius;
  return damped_collision_time(k, m_eff, c.damping); // 0 if overdamped
}

double stiffest_collision_time(const ContactConfig& c, const RadiusDistribution& d, double mass,
                               double max_overlap) {
  if (d.monodisperse())
    return stiffest_collision_time(c, d.radius, mass, max_overlap);
  // Equal pairs of radius r: k = s/r, m_eff = m(r)/2 with m(r) = rho r^3.
  const double s = c.exponent == 1.0 ? c.kn : 1.5 * c.kn * std::sqrt(max_overlap);
  const double rho = mass / (d.radius * d.radius * d.radius);
  auto equal_pair = [&](double r) {
    const double q = r / d.radius;
    return damped_collision_time(s / r, 0.5 * (mass * (q * q * q)), c.damping);
  };
  const double r_min = d.min();
  if (equal_pair(r_min) == 0.0)
    return 0.0; // the smallest spheres' contact is overdamped
  const double r_star = c.damping * std::sqrt(0.75 / (s * rho));
  return equal_pair(std::clamp(r_star, r_min, d.max()));
}

double sphere_mass(const PreparationSpec& p) {
  return p.density > 0 ? p.density * 4.0 / 3.0 * units::pi * std::pow(p.radius, 3)
                       : std::pow(p.radius, 3);
}

RadiusDistribution radius_distribution(const PreparationSpec& p) {
  RadiusDistribution d;
  d.kind = p.distribution;
  d.radius = p.radius;
  d.spread = p.spread;
  return d;
}

std::string parameter_text(double v) {
  std::ostringstream o;
  o << v;
  return o.str();
}

RunSpec read_run_parameters(const params::Registry& r) {
  RunSpec s;
  PreparationSpec& p = s.preparation;
  p.method = r.get("Particles/Preparation");
  p.particles = static_cast<std::size_t>(r.get_integer("Particles/Number"));
  p.volume_fraction = r.get_double("Particles/Volume fraction");
  p.radius = r.get_double("Particles/Radius");
  p.distribution = parse_radius_distribution(r.get("Particles/Radius distribution"),
                                             "Particles/Radius distribution");
  p.spread = r.get_double("Particles/Radius spread");
  if (p.distribution == RadiusDistribution::Kind::mono && p.spread != 0.0)
    throw InputError("Particles/Radius spread", parameter_text(p.spread),
                     "0 with Radius distribution = mono (a spread needs uniform or lognormal)");
  if (p.distribution == RadiusDistribution::Kind::lognormal &&
      p.spread > RadiusDistribution::max_lognormal_spread)
    throw InputError("Particles/Radius spread", parameter_text(p.spread),
                     "in [0, 0.5] for Radius distribution = lognormal (sigma of ln r)");
  if (p.method == "fcc" && !radius_distribution(p).monodisperse())
    throw InputError("Particles/Radius distribution", r.get("Particles/Radius distribution"),
                     "mono (or Radius spread = 0) with Preparation = fcc, a lattice of equal "
                     "spheres; use Preparation = random for a size distribution");
  p.density = r.get_double("Particles/Density");
  p.velocity = r.get_double("Particles/Initial velocity");
  p.seed = static_cast<std::uint64_t>(r.get_integer("Particles/Seed"));
  if (p.method == "state") {
    const std::string list = r.get("Particles/State file");
    std::string item;
    std::istringstream in(list);
    while (std::getline(in, item, ','))
      if (const std::string f = trim(item); !f.empty())
        p.state_files.push_back(f);
    if (p.state_files.empty())
      throw InputError("Particles/State file", list,
                       "one state file (or one per MPI rank) when Preparation = state");
    for (const std::string& f : p.state_files)
      if (!std::filesystem::exists(f))
        throw InputError("Particles/State file", f, "an existing state file (no such file)");
  } else if (p.method == "fcc") {
    const long k = std::lround(std::cbrt(double(p.particles) / 4.0));
    if (std::size_t(4 * k * k * k) != p.particles)
      throw InputError("Particles/Number", std::to_string(p.particles),
                       "an FCC preparation needs 4 k^3 spheres (e.g. 256, 500, 864, 2048, 4000)");
  } else if (p.volume_fraction > 0.62) {
    throw InputError("Particles/Volume fraction", parameter_text(p.volume_fraction),
                     radius_distribution(p).monodisperse()
                         ? "random placement reaches at most 0.62 (below random close packing); "
                           "use fcc"
                         : "random placement reaches at most 0.62 (below random close packing), "
                           "also with a size distribution");
  }

  ContactConfig& c = s.config.contact;
  c.exponent = r.get("Contact/Normal model") == "hertz" ? 1.5 : 1.0;
  c.kn = r.get_double("Contact/Kn");
  c.damping = r.get_double("Contact/Damping");
  c.forbid_tension = r.get_bool("Contact/Forbid tension");
  c.kt_ratio = r.get_double("Contact/Kt ratio");
  c.mu = r.get_double("Contact/Friction");
  c.tangential_damping = r.get_double("Contact/Tangential damping");
  c.dashpot_sign = r.get_bool("Negative control/Flip dashpot sign") ? -1.0 : 1.0;
  s.config.streaming_in_relative_velocity = !r.get_bool("Negative control/Drop streaming term");
  s.config.barostat.enabled = r.get_bool("Barostat/Enabled");
  s.config.barostat.target_szz = r.get_double("Barostat/Target normal stress");
  s.config.barostat.relaxation_time = r.get_double("Barostat/Relaxation time");
  if (s.config.barostat.enabled && !(s.config.barostat.target_szz < 0.0))
    throw InputError("Barostat/Target normal stress", parameter_text(s.config.barostat.target_szz),
                     "a negative number (compressive sigma_zz, tension-positive convention)");

  s.config.shear = params::read_schedule(r);
  if (s.config.shear.quantity() != DrivenQuantity::shear_rate)
    throw InputError("Schedule/Driven quantity", to_string(s.config.shear.quantity()),
                     "the DEM is driven by a shear rate");
  if (s.config.shear.units() != "nondimensional")
    throw InputError("Schedule/Units", s.config.shear.units(),
                     "the DEM runs in nondimensional units");

  const double t_c = stiffest_collision_time(c, radius_distribution(p), sphere_mass(p),
                                             r.get_double("Contact/Expected max overlap"));
  double period = INFINITY;
  for (const auto& seg : s.config.shear.segments())
    if (seg.kind == SegmentKind::oscillate)
      period = std::min(period, seg.period);
  double dt = r.get_double("Numerics/Time step");
  if (dt == 0.0) {
    dt = std::min(t_c / 50.0, period / 200.0);
    if (!(dt > 0.0) || !std::isfinite(dt))
      throw InputError("Numerics/Time step", "0",
                       "cannot choose a default: the contact is overdamped (set Time step)");
  } else if (t_c > 0.0 && dt > t_c / 10.0) {
    throw InputError("Numerics/Time step", parameter_text(dt),
                     "must be <= t_c/10 = " + parameter_text(t_c / 10.0) +
                         " (stiffest collision time " + parameter_text(t_c) + ")");
  }
  s.config.dt = dt;
  s.config.seed = p.seed + 2; // the kicks of perturb segments (Sec. IV)
  s.config.skin = r.get_double("Numerics/Skin");
  s.config.threads = static_cast<unsigned>(r.get_integer("Numerics/Threads"));

  OutputSpec& o = s.output;
  o.file = r.get("Output/File");
  if (o.file.empty())
    throw InputError("Output/File", "", "a file name");
  o.sample_interval = r.get_double("Output/Sample interval");
  if (o.sample_interval < dt)
    throw InputError("Output/Sample interval", parameter_text(o.sample_interval),
                     "must be at least the time step " + parameter_text(dt));
  o.snapshot_times = parse_number_list(r.get("Output/Snapshot times"), "Output/Snapshot times",
                                       "comma-separated times");
  for (double t : o.snapshot_times)
    if (t > s.config.shear.end_time())
      throw InputError("Output/Snapshot times", parameter_text(t),
                       "times within the schedule [0, " +
                           parameter_text(s.config.shear.end_time()) + "]");
  std::sort(o.snapshot_times.begin(), o.snapshot_times.end());
  o.vtu = r.get_bool("Output/VTU");
  o.checkpoint_seconds = r.get_double("Output/Checkpoint interval");
  o.csv = r.get_bool("Output/CSV");
  o.state_times =
      parse_number_list(r.get("Output/State times"), "Output/State times", "comma-separated times");
  for (double t : o.state_times)
    if (t > s.config.shear.end_time())
      throw InputError("Output/State times", parameter_text(t),
                       "times within the schedule [0, " +
                           parameter_text(s.config.shear.end_time()) + "]");
  std::sort(o.state_times.begin(), o.state_times.end());
  s.statistics = r.get_bool("Age statistics/Enabled");
  stats::AgeStatisticsSettings& st = s.statistics_settings;
  st.window_start = r.get_double("Age statistics/Window start");
  st.window_end = r.get_double("Age statistics/Window end");
  if (st.window_end == 0.0)
    st.window_end = s.config.shear.end_time();
  if (s.statistics && st.window_end > s.config.shear.end_time())
    throw InputError("Age statistics/Window end", parameter_text(st.window_end),
                     "at most the end of the schedule, " +
                         parameter_text(s.config.shear.end_time()));
  st.interval = r.get_double("Age statistics/Sampling interval");
  st.blocks = int(r.get_integer("Age statistics/Blocks"));
  st.tail_start = r.get_double("Age statistics/Tail start");
  st.confidence = r.get_double("Age statistics/Confidence");
  st.age_resolution = s.config.dt; // recorded ages are multiples of the time step
  st.partition =
      AgePartition::parse(r.get("Age statistics/Age partition"), "Age statistics/Age partition");
  st.stress_ages = parse_number_list(r.get("Age statistics/Stress ages"),
                                     "Age statistics/Stress ages", "comma-separated ages >= 0");
  st.direction_groups.clear();
  {
    std::stringstream ss(r.get("Age statistics/Direction age groups"));
    std::string item;
    while (std::getline(ss, item, ',')) {
      if (item.find_first_not_of(" \t") == std::string::npos)
        continue;
      const auto colon = item.find(':');
      char* end = nullptr;
      const double lo = colon == std::string::npos ? NAN : std::strtod(item.c_str(), &end);
      const std::string hi_text = colon == std::string::npos ? "" : item.substr(colon + 1);
      const double hi =
          hi_text.find("inf") != std::string::npos ? INFINITY : std::strtod(hi_text.c_str(), &end);
      if (!(lo >= 0.0) || !(hi > lo))
        throw InputError("Age statistics/Direction age groups", item,
                         "groups LO:HI with 0 <= LO < HI (HI may be inf), comma-separated");
      st.direction_groups.push_back({lo, hi});
    }
  }
  if (s.statistics)
    st.validate();
  s.config.validate();
  s.resolved = r.resolved();
  return s;
}

} // namespace enduring::dem
