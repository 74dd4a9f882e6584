#include "fem/couette_main.hpp"

#include "common/error.hpp"
#include "common/hdf5.hpp"
#include "common/version.hpp"
#include "coupling/law_prm.hpp"
#include "fem/age_spectrum_material.hpp"
#include "fem/law_units.hpp"
#include "fem/maxwell.hpp"
#include "fem/viscous_material.hpp"

#include <deal.II/base/mpi.h>

#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <optional>
#include <sstream>
#include <unistd.h>

namespace enduring::fem {

namespace {

const char* const usage = "enduring couette CELL.prm (--law LAW.prm | --material maxwell) "
                          "[-o OUT.h5] [--restart] [--print-parameters]";

std::string text(double v) {
  std::ostringstream o;
  o.precision(17);
  o << v;
  return o.str();
}

struct CommandLine {
  std::string cell, law, material, output;
  bool print = false, restart = false;
  std::uint64_t stop_after_steps = 0; // test hook: behave as if signalled after this many steps
};

CommandLine parse_command_line(const std::vector<std::string>& args) {
  CommandLine c;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    auto value = [&](const std::string& what) {
      if (i + 1 >= args.size())
        throw InputError("command line", a, what + " expected after it; usage: " + usage);
      return args[++i];
    };
    if (a == "--print-parameters")
      c.print = true;
    else if (a == "--law")
      c.law = value("LAW.prm");
    else if (a == "--material")
      c.material = value("a material name");
    else if (a == "-o")
      c.output = value("OUT.h5");
    else if (a == "--restart")
      c.restart = true;
    else if (a == "--stop-after-steps") {
      const std::string v = value("a number of steps");
      char* end = nullptr;
      const unsigned long long n = std::strtoull(v.c_str(), &end, 10);
      if (v.empty() || *end != '\0' || n == 0 || v[0] == '-')
        throw InputError("--stop-after-steps", v, "a positive number of steps");
      c.stop_after_steps = n;
    } else if (!a.empty() && a[0] == '-')
      throw InputError("command line", a, std::string("unknown option; usage: ") + usage);
    else if (c.cell.empty())
      c.cell = a;
    else
      throw InputError("command line", a, std::string("one CELL.prm only; usage: ") + usage);
  }
  if (c.print)
    return c;
  if (c.cell.empty())
    throw InputError("command line", "", std::string("CELL.prm missing; usage: ") + usage);
  if (c.law.empty() == c.material.empty())
    throw InputError("command line", c.law.empty() ? "" : "--law " + c.law + " --material",
                     std::string("exactly one of --law LAW.prm or --material maxwell; usage: ") +
                         usage);
  if (!c.material.empty() && c.material != "maxwell")
    throw InputError("--material", c.material, "maxwell (the built-in verification material)");
  return c;
}

void require_positive(const params::Registry& r, const std::string& key) {
  if (!(r.get_double(key) > 0.0))
    throw InputError(key, r.get(key), "a number > 0");
}

// Converts a schedule's values and times to code units.
Schedule schedule_to_code(const Schedule& s, const units::SIScale& scale) {
  using units::Quantity;
  const Quantity value = s.quantity() == DrivenQuantity::torque ? Quantity::torque : Quantity::rate;
  std::vector<Segment> segments = s.segments();
  for (Segment& g : segments) {
    g.duration = scale.from_si(Quantity::time, g.duration);
    g.period = scale.from_si(Quantity::time, g.period);
    g.rate = scale.from_si(value, g.rate);
    g.amplitude =
        scale.from_si(g.kind == SegmentKind::perturb ? Quantity::velocity : value, g.amplitude);
    g.kick_rate = scale.from_si(Quantity::rate, g.kick_rate);
    g.from = scale.from_si(value, g.from);
    g.to = scale.from_si(value, g.to);
  }
  return Schedule(segments, s.quantity(), "nondimensional");
}

// The age-spectrum law inside the material (also under a dashpot), or null.
const AgeSpectrumMaterial* age_spectrum(const Material& m) {
  if (const auto* v = dynamic_cast<const ViscousMaterial*>(&m))
    return age_spectrum(v->inner());
  return dynamic_cast<const AgeSpectrumMaterial*>(&m);
}

std::string stem_of(const std::string& h5) {
  return h5.substr(0, h5.size() - 3);
}

} // namespace

void declare_cell_parameters(params::Registry& r) {
  namespace P = params::Patterns;
  r.enter("Geometry");
  r.declare("Inner radius", "1", P::Double(0), "R_i of the inner cylinder (length; > 0).");
  r.declare("Outer radius", "2", P::Double(0), "R_o of the outer cylinder (length; > R_i).");
  r.declare("Height", "1", P::Double(0), "Height H of the gap (length; > 0).");
  r.leave();
  r.enter("Mesh");
  r.declare("Radial cells", "8", P::Integer(1, 100000), "Coarse cells across the gap.");
  r.declare("Axial cells", "4", P::Integer(1, 100000), "Coarse cells over the height.");
  r.declare("Radial grading", "1", P::Double(1e-3, 1e3),
            "Width of the outermost over the innermost coarse radial cell (geometric); > 1 "
            "concentrates cells at the inner wall, where the shear band forms.");
  r.declare("Radial subdivisions", "1", P::Integer(1, 4096),
            "Each coarse radial cell inside Subdivision radius is split into this many equal "
            "radial cells (in r only, no hanging nodes): doubling it halves h there, the "
            "refinement study of the shear-band width.");
  r.declare("Subdivision radius", "0", P::Double(0),
            "Radial subdivisions apply to the coarse cells whose inner radius is below this "
            "(length; 0: every cell). Put it beyond the band edge to refine the band only.");
  r.declare("Global refinements", "0", P::Integer(0, 12), "Uniform refinements of the mesh.");
  r.declare("Inner wall refinements", "0", P::Integer(0, 12),
            "Extra refinements of the cells touching the inner wall (hanging nodes).");
  r.declare("Degree", "2", P::Integer(1, 6), "Polynomial degree p of FE_Q(p).");
  r.leave();
  r.enter("Boundary");
  r.declare("Bottom", "no-slip", P::Selection("no-slip|free-slip"),
            "Bottom wall z = 0: no-slip (u = 0) or free-slip (no traction; with the free top "
            "this is the z-invariant planar annulus).");
  r.declare("Outer wall", "fixed", P::Selection("fixed|co-rotating"),
            "Outer cylinder: fixed, or turning with the inner one (rigid rotation; needs an "
            "angular velocity schedule).");
  r.leave();
  params::declare_schedule(r, "steady(rate=0.01, duration=5); stop(duration=5)",
                           "angular velocity");
  r.enter("Time");
  r.declare("Time step", "0.01", P::Double(0), "Backward-Euler step (time; > 0).");
  r.declare("Density", "0", P::Double(0),
            "Mass density rho of the material (density); 0 is the quasi-static cell.");
  r.leave();
  r.enter("Solver");
  r.declare("Linear solver", "gmres", P::Selection("gmres|cg"),
            "PETSc Krylov solver with BoomerAMG; cg needs a symmetric tangent.");
  r.declare("Linear tolerance", "1e-12", P::Double(1e-16, 1e-2),
            "Each linear solve stops at |b - K du| <= tolerance * max(|b|, force scale) (true "
            "residual; the force scale is the norm of the residual's terms without "
            "cancellation).");
  r.declare("Newton tolerance", "1e-10", P::Double(1e-15, 1e-2),
            "Newton stops when |du| <= tolerance * (largest |u| so far).");
  r.declare("Max Newton iterations", "25", P::Integer(1, 1000),
            "A step that needs more is cut (Minimum time step) or fails the run (the state is "
            "not committed).");
  r.declare("Minimum time step", "0", P::Double(0),
            "A step whose Newton iteration or linear solve fails is retried from the committed "
            "state in sub-steps of half the length, down to this length (time; 0: Time step / "
            "1024; at most Time step); the steps still end on multiples of Time step.");
  r.declare("Maximum strain increment", "0", P::Double(0),
            "A converged sub-step whose largest strain increment |L| dt (gamma_dot dt in simple "
            "shear) exceeds this is cut like a failed one (0: no limit): a large increment at a "
            "wall in a start-up can land Newton on a spurious solution of the law's rotation.");
  r.declare("Line search", "true", P::Bool(),
            "Backtracking (Armijo) line search on the residual norm of the Newton updates.");
  r.declare("Direct solver max dofs", "300000", P::Integer(0),
            "When GMRES/CG with BoomerAMG fails, systems of at most this many dofs are solved by "
            "MUMPS (LU); 0: never.");
  r.leave();
  r.enter("Units");
  r.declare("System", "nondimensional", P::Selection("nondimensional|SI"),
            "Units of every dimensional entry and of the outputs: the paper's nondimensional "
            "units (m = R = 1, K_n = 2e5), or SI converted with the scale below "
            "(common/units.hpp). Schedule/Units must agree.");
  r.declare("Law", "nondimensional", P::Selection("nondimensional|SI"),
            "Units of LAW.prm's dimensional entries (ages, rates, stiffnesses, formation "
            "rates, onset stress): nondimensional (as `enduring fit` writes them) or SI, "
            "converted with the scale below in one place (fem/law_units.hpp).");
  r.declare("Particle radius", "5e-5", P::Double(0), "SI scale: particle radius (m).");
  r.declare("Solid density", "2650", P::Double(0), "SI scale: solid density (kg/m^3).");
  r.declare("Time unit", "2e-3", P::Double(0), "SI scale: the time unit (s).");
  r.leave();
  r.enter("Maxwell material");
  r.declare("Shear modulus", "1", P::Double(0), "G (stress), for --material maxwell.");
  r.declare("Relaxation", "constant", P::Selection("constant|rate"),
            "constant tau, or tau = c_s / gamma_eq (Eq. 23).");
  r.declare("Relaxation time", "1", P::Double(0), "tau (time) when constant.");
  r.declare("c_s", "1", P::Double(0), "tau gamma_eq = c_s (Eq. 23) when rate-dependent.");
  r.declare("Regularization rate", "1e-6", P::Double(0),
            "gamma_0 in gamma_eq = sqrt(2 D:D + gamma_0^2) (rate; > 0).");
  r.leave();
  r.enter("Regularization");
  r.declare("Viscosity", "0", P::Double(0),
            "eta (stress x time) of a Newtonian dashpot 2 eta D in parallel with the material "
            "at every point (fem/viscous_material.hpp; fem/README.md, \"Localization\"): a "
            "rate-dependent stress that keeps the incremental problem elliptic where the law's "
            "steady flow curve decreases with the rate; 0: none.");
  r.leave();
  r.enter("Output");
  r.declare("File", "couette.h5", P::Anything(),
            "HDF5 output (written as FILE.part, renamed when complete). CSV files and the "
            "field directory take its name without .h5: STEM_torque.csv, STEM_profiles.csv, "
            "STEM_fields/fields.pvd.");
  r.declare("CSV", "true", P::Bool(), "Also write the torque history and profiles as CSV.");
  r.declare("Profile times", "", P::List(P::Double(0)),
            "Comma-separated times (time) after which radial profiles are recorded.");
  r.declare("Profile points", "50", P::Integer(2, 100000), "Radii per profile.");
  r.declare("Profile height", "0.5", P::Double(0, 1), "z / H of the profile line.");
  r.declare("Band threshold", "0.1", P::Double(0, 1),
            "Shear-band width (/profiles/band_width): distance from the inner wall to where "
            "|gamma| first falls below this fraction of its maximum on the line Profile "
            "height, both found on the finite-element field (not on the profile points).");
  r.declare("Field interval", "0", P::Integer(0),
            "Steps between VTU/PVTU field outputs (0: none).");
  r.declare("Checkpoint interval", "600", P::Double(0),
            "Wall-clock seconds between checkpoints FILE.ckpt (+ FILE.ckpt.mesh-N*: mesh, "
            "velocity and law state); 0: only on SIGINT/SIGTERM. Continue with --restart.");
  r.leave();
}

CouetteRun resolve_couette(const std::vector<std::string>& args) {
  using units::Quantity;
  const CommandLine c = parse_command_line(args);
  params::Registry r;
  declare_cell_parameters(r);
  r.parse_file(c.cell);
  CouetteRun run;
  run.si = r.get("Units/System") == "SI";
  for (const char* key : {"Units/Particle radius", "Units/Solid density", "Units/Time unit"})
    require_positive(r, key);
  run.scale.radius_m = r.get_double("Units/Particle radius");
  run.scale.density_kg_m3 = r.get_double("Units/Solid density");
  run.scale.time_unit_s = r.get_double("Units/Time unit");
  const auto code = [&](Quantity q, const std::string& key) {
    const double v = r.get_double(key);
    return run.si ? run.scale.from_si(q, v) : v;
  };

  CellParameters& p = run.cell;
  for (const char* key : {"Geometry/Inner radius", "Geometry/Height", "Time/Time step"})
    require_positive(r, key);
  p.inner_radius = code(Quantity::length, "Geometry/Inner radius");
  p.outer_radius = code(Quantity::length, "Geometry/Outer radius");
  p.height = code(Quantity::length, "Geometry/Height");
  if (!(p.outer_radius > p.inner_radius))
    throw InputError("Geometry/Outer radius", r.get("Geometry/Outer radius"),
                     "a radius > Inner radius = " + r.get("Geometry/Inner radius"));
  p.radial_cells = static_cast<unsigned>(r.get_integer("Mesh/Radial cells"));
  p.axial_cells = static_cast<unsigned>(r.get_integer("Mesh/Axial cells"));
  p.radial_grading = r.get_double("Mesh/Radial grading");
  p.radial_subdivisions = static_cast<unsigned>(r.get_integer("Mesh/Radial subdivisions"));
  p.subdivision_radius = code(Quantity::length, "Mesh/Subdivision radius");
  if (p.subdivision_radius > 0.0 && !(p.subdivision_radius > p.inner_radius))
    throw InputError("Mesh/Subdivision radius", r.get("Mesh/Subdivision radius"),
                     "0 (every cell) or a radius > Inner radius = " +
                         r.get("Geometry/Inner radius"));
  p.global_refinements = static_cast<unsigned>(r.get_integer("Mesh/Global refinements"));
  p.inner_wall_refinements = static_cast<unsigned>(r.get_integer("Mesh/Inner wall refinements"));
  p.degree = static_cast<unsigned>(r.get_integer("Mesh/Degree"));
  p.bottom = r.get("Boundary/Bottom") == "no-slip" ? BottomWall::no_slip : BottomWall::free_slip;
  p.outer = r.get("Boundary/Outer wall") == "fixed" ? OuterWall::fixed : OuterWall::co_rotating;
  p.time_step = code(Quantity::time, "Time/Time step");
  p.density = code(Quantity::density, "Time/Density");
  p.linear_solver = r.get("Solver/Linear solver") == "cg" ? LinearSolver::cg : LinearSolver::gmres;
  p.linear_tolerance = r.get_double("Solver/Linear tolerance");
  p.newton_tolerance = r.get_double("Solver/Newton tolerance");
  p.max_newton_iterations = static_cast<unsigned>(r.get_integer("Solver/Max Newton iterations"));
  p.min_time_step = r.get_double("Solver/Minimum time step") == 0.0
                        ? p.time_step / 1024.0
                        : code(Quantity::time, "Solver/Minimum time step");
  if (!(p.min_time_step <= p.time_step))
    throw InputError("Solver/Minimum time step", r.get("Solver/Minimum time step"),
                     "0 or a time in (0, Time step = " + r.get("Time/Time step") + "]");
  p.line_search = r.get_bool("Solver/Line search");
  p.max_strain_increment = r.get_double("Solver/Maximum strain increment");
  p.direct_solver_max_dofs =
      static_cast<std::uint64_t>(r.get_integer("Solver/Direct solver max dofs"));

  const Schedule schedule = params::read_schedule(r);
  if (schedule.quantity() == DrivenQuantity::shear_rate)
    throw InputError("Schedule/Driven quantity", "shear rate",
                     "angular velocity or torque (of the inner cylinder)");
  if (schedule.units() != r.get("Units/System"))
    throw InputError("Schedule/Units", schedule.units(),
                     "the same as Units/System = " + r.get("Units/System"));
  if (schedule.end_time() <= 0.0)
    throw InputError("Schedule/Segments", schedule.to_string(), "a schedule of positive length");
  p.drive = run.si ? schedule_to_code(schedule, run.scale) : schedule;
  if (p.outer == OuterWall::co_rotating && schedule.quantity() == DrivenQuantity::torque)
    throw InputError("Boundary/Outer wall", "co-rotating",
                     "fixed when Schedule/Driven quantity = torque");

  std::istringstream times(r.get("Output/Profile times"));
  for (std::string item; std::getline(times, item, ',');) {
    const double v = std::stod(item);
    if (v > schedule.end_time())
      throw InputError("Output/Profile times", r.get("Output/Profile times"),
                       "times within [0, " + text(schedule.end_time()) + "] (the schedule)");
    run.profile_times.push_back(run.si ? run.scale.from_si(Quantity::time, v) : v);
  }
  run.output = c.output.empty() ? r.get("Output/File") : c.output;
  if (run.output.size() < 4 || run.output.substr(run.output.size() - 3) != ".h5")
    throw InputError(c.output.empty() ? "Output/File" : "-o", run.output,
                     "a file name ending in .h5");
  run.csv = r.get_bool("Output/CSV");
  run.profile_points = static_cast<unsigned>(r.get_integer("Output/Profile points"));
  run.profile_height = r.get_double("Output/Profile height");
  run.band_threshold = r.get_double("Output/Band threshold");
  run.field_interval = static_cast<unsigned>(r.get_integer("Output/Field interval"));
  run.checkpoint_seconds = r.get_double("Output/Checkpoint interval");
  run.restart = c.restart;
  run.stop_after_steps = c.stop_after_steps;

  if (c.material == "maxwell") {
    // Read in Units/System, converted in fem/law_units.cpp.
    MaxwellParameters m;
    m.shear_modulus = r.get_double("Maxwell material/Shear modulus");
    m.relaxation = r.get("Maxwell material/Relaxation") == "constant"
                       ? MaxwellParameters::Relaxation::constant
                       : MaxwellParameters::Relaxation::rate;
    m.relaxation_time = r.get_double("Maxwell material/Relaxation time");
    m.c_s = r.get_double("Maxwell material/c_s");
    m.regularization_rate = r.get_double("Maxwell material/Regularization rate");
    run.material = std::make_shared<JaumannMaxwell>(
        run.si ? convert_maxwell(m, run.scale, UnitDirection::to_code) : m);
  } else {
    // LAW.prm in Units/Law; the cell runs the law in code units (fem/law_units.cpp).
    const law::Parameters law = law::read_file(c.law);
    run.material = std::make_shared<AgeSpectrumMaterial>(
        r.get("Units/Law") == "SI" ? convert_law(law, run.scale, UnitDirection::to_code) : law);
  }
  if (const double eta = r.get_double("Regularization/Viscosity"); eta > 0.0)
    run.material = std::make_shared<ViscousMaterial>(
        run.material, run.si ? eta / run.scale.unit(-1, 1, -1) : eta); // stress x time
  run.resolved_parameters = r.resolved();
  // What a checkpoint must have been written for: the cell and the material, with its law.
  run.identity = run.resolved_parameters + "\n" + run.material->describe();
  if (const auto* a = age_spectrum(*run.material))
    run.identity += "\n" + law::to_prm(a->law().parameters());
  return run;
}

namespace {

// Where the program is in its output plan; part of the checkpoint.
struct DriverState {
  std::uint64_t torque_rows = 0, profile_rows = 0;
  std::uint64_t next_profile = 0;
  std::uint64_t torque_csv_bytes = 0, profile_csv_bytes = 0;
  std::uint64_t generation = 0; ///< checkpoint number: the mesh files are PREFIX.mesh-N*
};

// The output files of one run: HDF5 (rank 0), CSV (rank 0), fields (all ranks). With resume,
// the .part files of the interrupted run are continued from the checkpoint's rows and bytes.
class Outputs {
public:
  Outputs(const CouetteRun& run, const CouetteCell& cell, MPI_Comm comm,
          const DriverState* resume = nullptr)
      : run_(run), root_(dealii::Utilities::MPI::this_mpi_process(comm) == 0),
        stem_(stem_of(run.output)) {
    if (!root_)
      return;
    if (resume) {
      reopen(*resume);
      return;
    }
    file_ = std::make_unique<h5::File>(h5::File::create(run.output));
    file_->attr("schema_version", h5::schema_version);
    file_->attr("program", "enduring couette");
    file_->attr("version", version());
    file_->attr("git_sha", git_sha());
    file_->attr("parameters", run.resolved_parameters);
    file_->attr("material", run.material->describe());
    if (const auto* a = age_spectrum(*run.material))
      file_->attr("law", law::to_prm(a->law().parameters()));
    file_->attr("units", run.si ? "SI" : "nondimensional (m = R = 1, K_n = 2e5)");
    const h5::Location mesh = file_->group("mesh");
    mesh.attr("dofs", static_cast<std::int64_t>(cell.n_dofs()));
    mesh.attr("cells", static_cast<std::int64_t>(cell.n_active_cells()));
    mesh.attr("degree", static_cast<std::int64_t>(run.cell.degree));
    const h5::Location torque = file_->group("torque");
    for (const char* name : torque_names)
      torque_.push_back(torque.series(name, {}));
    const h5::Location profiles = file_->group("profiles");
    std::vector<double> r(run.profile_points);
    for (unsigned k = 0; k < run.profile_points; ++k)
      r[k] =
          out(units::Quantity::length,
              run.cell.inner_radius +
                  (k + 0.5) * (run.cell.outer_radius - run.cell.inner_radius) / run.profile_points);
    profiles.write("r", r);
    profiles.attr("z", out(units::Quantity::length, run.profile_height * run.cell.height));
    profile_time_ = profiles.series("time", {});
    band_ = profiles.series("band_width", {});
    for (const char* name : profile_names)
      profile_.push_back(profiles.series(name, {run.profile_points}));
    if (run.csv) {
      torque_csv_.open(stem_ + "_torque.csv.part");
      torque_csv_.precision(12);
      torque_csv_ << "time,angular_velocity,angle,torque_wall,torque_reaction,"
                     "newton_iterations\n";
      profile_csv_.open(stem_ + "_profiles.csv.part");
      profile_csv_.precision(12);
      profile_csv_ << "time,r,velocity,shear_rate,stress_rtheta,stress_thetaz,stress_rr,"
                      "stress_thetatheta,stress_zz\n";
    }
  }

  void torque(const StepReport& s) {
    if (!root_)
      return;
    using units::Quantity;
    const double row[] = {out(Quantity::time, s.time),
                          out(Quantity::rate, s.angular_velocity),
                          s.angle,
                          out(Quantity::torque, s.torque_wall),
                          out(Quantity::torque, s.torque_reaction),
                          double(s.newton_iterations),
                          double(s.linear_iterations),
                          double(s.substeps)};
    for (std::size_t i = 0; i < torque_.size(); ++i)
      torque_[i].append(&row[i]);
    if (torque_csv_.is_open())
      torque_csv_ << row[0] << ',' << row[1] << ',' << row[2] << ',' << row[3] << ',' << row[4]
                  << ',' << s.newton_iterations << '\n';
    if (torque_[0].rows() % 100 == 0)
      file_->flush();
  }

  // One profile and the band width of CouetteCell::shear_band_width (on the FE field).
  void profile(double time, const std::vector<ProfilePoint>& pts, double band_width) {
    if (!root_)
      return;
    using units::Quantity;
    const double t = out(Quantity::time, time);
    const double band = out(Quantity::length, band_width);
    profile_time_.append(&t);
    band_.append(&band);
    std::vector<std::vector<double>> rows(7);
    for (const auto& q : pts) {
      const double v[] = {
          out(Quantity::velocity, q.velocity),    out(Quantity::rate, q.shear_rate),
          out(Quantity::stress, q.stress_rtheta), out(Quantity::stress, q.stress_thetaz),
          out(Quantity::stress, q.stress_rr),     out(Quantity::stress, q.stress_thetatheta),
          out(Quantity::stress, q.stress_zz)};
      for (int i = 0; i < 7; ++i)
        rows[i].push_back(v[i]);
      if (profile_csv_.is_open()) {
        profile_csv_ << t << ',' << out(Quantity::length, q.r);
        for (double x : v)
          profile_csv_ << ',' << x;
        profile_csv_ << '\n';
      }
    }
    for (int i = 0; i < 7; ++i)
      profile_[i].append(rows[i]);
    file_->flush();
  }

  std::string field_directory() const { return stem_ + "_fields"; }

  // Flushes everything and records rows and bytes written (rank 0; other ranks keep d).
  void flush(DriverState& d) {
    if (!root_)
      return;
    file_->flush();
    d.torque_rows = torque_[0].rows();
    d.profile_rows = profile_time_.rows();
    if (torque_csv_.is_open()) {
      torque_csv_.flush();
      profile_csv_.flush();
      d.torque_csv_bytes = static_cast<std::uint64_t>(torque_csv_.tellp());
      d.profile_csv_bytes = static_cast<std::uint64_t>(profile_csv_.tellp());
    }
  }

  // Closes and renames everything (.part -> final name).
  void commit() {
    if (!root_)
      return;
    file_->commit();
    if (torque_csv_.is_open()) {
      torque_csv_.close();
      profile_csv_.close();
      std::filesystem::rename(stem_ + "_torque.csv.part", stem_ + "_torque.csv");
      std::filesystem::rename(stem_ + "_profiles.csv.part", stem_ + "_profiles.csv");
    }
  }

private:
  static constexpr const char* torque_names[] = {"time",
                                                 "angular_velocity",
                                                 "angle",
                                                 "wall",
                                                 "reaction",
                                                 "newton_iterations",
                                                 "linear_iterations",
                                                 "substeps"};
  static constexpr const char* profile_names[] = {
      "velocity",  "shear_rate",        "stress_rtheta", "stress_thetaz",
      "stress_rr", "stress_thetatheta", "stress_zz"};

  // The interrupted run's files, cut back to what the checkpoint had written.
  void reopen(const DriverState& d) {
    file_ = std::make_unique<h5::File>(h5::File::reopen_part(run_.output));
    const h5::Location torque = file_->open_group("torque");
    for (const char* name : torque_names) {
      torque_.push_back(torque.reopen_series(name));
      torque_.back().truncate(d.torque_rows);
    }
    const h5::Location profiles = file_->open_group("profiles");
    profile_time_ = profiles.reopen_series("time");
    profile_time_.truncate(d.profile_rows);
    band_ = profiles.reopen_series("band_width");
    band_.truncate(d.profile_rows);
    for (const char* name : profile_names) {
      profile_.push_back(profiles.reopen_series(name));
      profile_.back().truncate(d.profile_rows);
    }
    if (run_.csv) {
      const auto resume_csv = [](std::ofstream& f, const std::string& name, std::uint64_t bytes) {
        std::filesystem::resize_file(name, bytes);
        f.open(name, std::ios::app);
        f.precision(12);
      };
      resume_csv(torque_csv_, stem_ + "_torque.csv.part", d.torque_csv_bytes);
      resume_csv(profile_csv_, stem_ + "_profiles.csv.part", d.profile_csv_bytes);
    }
  }

  double out(units::Quantity q, double v) const { return run_.si ? run_.scale.to_si(q, v) : v; }

  const CouetteRun& run_;
  bool root_;
  std::string stem_;
  std::unique_ptr<h5::File> file_;
  std::vector<h5::Series> torque_, profile_;
  h5::Series profile_time_, band_;
  std::ofstream torque_csv_, profile_csv_;
};

std::string checkpoint_file(const std::string& output) {
  return output + ".ckpt";
}

std::string mesh_prefix(const std::string& ckpt, std::uint64_t generation) {
  return ckpt + ".mesh-" + std::to_string(generation);
}

void remove_mesh_files(const std::string& prefix) {
  for (const char* suffix : {"", ".info", "_fixed.data", "_variable.data"})
    std::filesystem::remove(prefix + suffix);
}

// The checkpoint's HDF5 file (rank 0 writes it after every rank has saved the mesh files).
void write_checkpoint_file(const std::string& file, const std::string& identity,
                           const CellCheckpoint& k, const DriverState& d) {
  h5::File f = h5::File::create(file);
  f.attr("kind", "enduring couette checkpoint");
  f.attr("identity", identity);
  const h5::Location c = f.group("cell");
  const StepReport& r = k.last;
  c.attr("scalars", std::vector<double>{k.time, k.angle, k.velocity_scale, double(k.steps),
                                        double(k.attach_handle)});
  c.attr("last",
         std::vector<double>{r.time, r.angular_velocity, r.angle, r.torque_wall, r.torque_reaction,
                             double(r.newton_iterations), double(r.linear_iterations)});
  std::vector<double> times;
  std::string names;
  for (const auto& [time, name] : k.fields) {
    times.push_back(time);
    names += name + "\n";
  }
  c.attr("field_times", times);
  c.attr("field_names", names);
  f.group("driver").attr("state",
                         std::vector<double>{double(d.torque_rows), double(d.profile_rows),
                                             double(d.next_profile), double(d.torque_csv_bytes),
                                             double(d.profile_csv_bytes), double(d.generation)});
  f.commit();
}

struct LoadedCheckpoint {
  CellCheckpoint cell;
  DriverState driver;
};

// Throws InputError (before any work) if the checkpoint is missing or was written for other
// input.
LoadedCheckpoint read_checkpoint_file(const std::string& file, const std::string& identity) {
  if (!std::filesystem::exists(file))
    throw InputError("--restart", file,
                     "needs the checkpoint of an unfinished run (written on SIGINT/SIGTERM or "
                     "every Output/Checkpoint interval)");
  const h5::File f = h5::File::open_read(file);
  if (!f.has_attr("kind") || f.attr_string("kind") != "enduring couette checkpoint")
    throw InputError("--restart", file, "is not a checkpoint of enduring couette");
  if (f.attr_string("identity") != identity)
    throw InputError("--restart", file,
                     "was written for other parameters or another law; restart with the "
                     "CELL.prm and --law/--material of that run");
  LoadedCheckpoint out;
  const h5::Location c = f.open_group("cell");
  const auto s = c.attr_vector("scalars"), l = c.attr_vector("last");
  CellCheckpoint& k = out.cell;
  k.time = s.at(0);
  k.angle = s.at(1);
  k.velocity_scale = s.at(2);
  k.steps = static_cast<std::uint64_t>(s.at(3));
  k.attach_handle = static_cast<unsigned>(s.at(4));
  StepReport& r = k.last;
  r.time = l.at(0);
  r.angular_velocity = l.at(1);
  r.angle = l.at(2);
  r.torque_wall = l.at(3);
  r.torque_reaction = l.at(4);
  r.newton_iterations = static_cast<unsigned>(l.at(5));
  r.linear_iterations = static_cast<unsigned>(l.at(6));
  const auto times = c.attr_vector("field_times");
  std::istringstream names(c.attr_string("field_names"));
  std::string name;
  for (double t : times) {
    std::getline(names, name);
    k.fields.emplace_back(t, name);
  }
  const auto d = f.open_group("driver").attr_vector("state");
  DriverState& driver = out.driver;
  driver.torque_rows = static_cast<std::uint64_t>(d.at(0));
  driver.profile_rows = static_cast<std::uint64_t>(d.at(1));
  driver.next_profile = static_cast<std::uint64_t>(d.at(2));
  driver.torque_csv_bytes = static_cast<std::uint64_t>(d.at(3));
  driver.profile_csv_bytes = static_cast<std::uint64_t>(d.at(4));
  driver.generation = static_cast<std::uint64_t>(d.at(5));
  if (!std::filesystem::exists(mesh_prefix(file, driver.generation) + ".info"))
    throw InputError("--restart", file,
                     "names the mesh files " + mesh_prefix(file, driver.generation) +
                         "*, which are missing");
  return out;
}

volatile std::sig_atomic_t stop_signal = 0;
extern "C" void on_couette_signal(int sig) {
  stop_signal = sig;
}

// One line, rewritten in place, when stderr is a terminal.
class Progress {
public:
  explicit Progress(bool root) : on_(root && isatty(fileno(stderr))) {}
  void update(const StepReport& s, double end) {
    const auto now = std::chrono::steady_clock::now();
    if (!on_ || now - last_ < std::chrono::milliseconds(250))
      return;
    last_ = now;
    std::fprintf(
        stderr, "\rcouette: t = %.6g / %.6g (%3.0f%%)  torque %.6g  Newton %u  sub-steps %u   ",
        s.time, end, 100.0 * s.time / end, s.torque_reaction, s.newton_iterations, s.substeps);
    std::fflush(stderr);
    shown_ = true;
  }
  void finish() {
    if (shown_)
      std::fprintf(stderr, "\n");
    shown_ = false;
  }
  ~Progress() { finish(); }

private:
  bool on_, shown_ = false;
  std::chrono::steady_clock::time_point last_{};
};

} // namespace

int couette_main(const std::vector<std::string>& args) {
  if (parse_command_line(args).print) {
    params::Registry r;
    declare_cell_parameters(r);
    r.print_defaults(std::cout);
    return exit_ok;
  }
  const CouetteRun run = resolve_couette(args); // every InputError happens here
  const std::string ckpt = checkpoint_file(run.output);
  if (!run.restart && std::filesystem::exists(ckpt))
    throw InputError("Output/File", run.output,
                     "an unfinished run left the checkpoint " + ckpt +
                         ": continue it with --restart, or remove it to start again");
  std::optional<LoadedCheckpoint> loaded;
  if (run.restart) {
    loaded = read_checkpoint_file(ckpt, run.identity);
    if (!std::filesystem::exists(run.output + ".part"))
      throw InputError("--restart", run.output + ".part",
                       "the unfinished output of the checkpointed run is missing");
  }

  int initialized = 0;
  MPI_Initialized(&initialized);
  std::unique_ptr<dealii::Utilities::MPI::MPI_InitFinalize> mpi;
  static int argc = 1;
  static char name[] = "enduring";
  static char* argv_storage[] = {name, nullptr};
  char** argv = argv_storage;
  if (!initialized)
    mpi = std::make_unique<dealii::Utilities::MPI::MPI_InitFinalize>(argc, argv, 1);
  const MPI_Comm comm = MPI_COMM_WORLD;
  const bool root = dealii::Utilities::MPI::this_mpi_process(comm) == 0;

  DriverState plan;
  std::unique_ptr<CouetteCell> cell_ptr;
  if (loaded) {
    plan = loaded->driver;
    cell_ptr = std::make_unique<CouetteCell>(comm, run.cell, run.material,
                                             mesh_prefix(ckpt, plan.generation), loaded->cell);
  } else {
    cell_ptr = std::make_unique<CouetteCell>(comm, run.cell, run.material);
  }
  CouetteCell& cell = *cell_ptr;
  Outputs outputs(run, cell, comm, loaded ? &plan : nullptr);
  if (run.field_interval > 0 && !loaded) {
    if (root)
      std::filesystem::create_directories(outputs.field_directory());
    MPI_Barrier(comm);
    cell.write_fields(outputs.field_directory(), "fields");
  }
  loaded.reset();

  // Collective: every rank saves its part of the mesh files, then rank 0 writes the HDF5
  // file that names them (renamed into place: a checkpoint is complete or absent) and
  // removes the previous generation.
  const auto save = [&]() {
    const std::uint64_t previous = plan.generation;
    ++plan.generation;
    const CellCheckpoint k = cell.save(mesh_prefix(ckpt, plan.generation));
    outputs.flush(plan);
    MPI_Barrier(comm);
    if (root) {
      write_checkpoint_file(ckpt, run.identity, k, plan);
      if (previous > 0)
        remove_mesh_files(mesh_prefix(ckpt, previous));
    }
    MPI_Barrier(comm);
  };

  stop_signal = 0;
  std::signal(SIGINT, on_couette_signal);
  std::signal(SIGTERM, on_couette_signal);
  const double z = run.profile_height * run.cell.height;
  std::vector<double> profile_times = run.profile_times;
  std::sort(profile_times.begin(), profile_times.end());
  auto last_checkpoint = std::chrono::steady_clock::now();
  {
    Progress progress(root);
    while (!cell.finished()) {
      const StepReport& s = cell.step();
      outputs.torque(s);
      bool due = false;
      while (plan.next_profile < profile_times.size() &&
             profile_times[plan.next_profile] <= s.time + 1e-9 * run.cell.time_step) {
        due = true;
        ++plan.next_profile;
      }
      if (due) {
        const std::vector<ProfilePoint> profile = cell.radial_profile(z, run.profile_points);
        outputs.profile(s.time, profile, cell.shear_band_width(z, run.band_threshold));
      }
      if (run.field_interval > 0 && cell.steps_taken() % run.field_interval == 0)
        cell.write_fields(outputs.field_directory(), "fields");
      progress.update(s, run.cell.drive.end_time());
      // One decision for all ranks: a signal on any rank, rank 0's checkpoint clock.
      const auto now = std::chrono::steady_clock::now();
      if (run.stop_after_steps > 0 && cell.steps_taken() >= run.stop_after_steps)
        stop_signal = SIGTERM;
      int flags[2] = {static_cast<int>(stop_signal),
                      root && run.checkpoint_seconds > 0 &&
                          std::chrono::duration<double>(now - last_checkpoint).count() >
                              run.checkpoint_seconds};
      MPI_Allreduce(MPI_IN_PLACE, flags, 2, MPI_INT, MPI_MAX, comm);
      if (flags[0] != 0) {
        save();
        progress.finish();
        if (root)
          std::cerr << "enduring couette: stopped by signal " << flags[0] << " at t = " << s.time
                    << "; checkpoint " << ckpt << " written (continue with --restart); the "
                    << "partial output " << run.output << ".part is readable\n";
        std::signal(SIGINT, SIG_DFL);
        std::signal(SIGTERM, SIG_DFL);
        return 128 + flags[0];
      }
      if (flags[1] != 0) {
        save();
        last_checkpoint = std::chrono::steady_clock::now();
      }
    }
  }
  std::signal(SIGINT, SIG_DFL);
  std::signal(SIGTERM, SIG_DFL);
  outputs.commit();
  MPI_Barrier(comm);
  if (root && plan.generation > 0) {
    remove_mesh_files(mesh_prefix(ckpt, plan.generation));
    std::filesystem::remove(ckpt);
  }
  if (root)
    std::cout << "couette: " << cell.steps_taken() << " steps, " << cell.n_dofs() << " dofs on "
              << dealii::Utilities::MPI::n_mpi_processes(comm) << " rank(s); wrote " << run.output
              << "\n";
  return exit_ok;
}

} // namespace enduring::fem
