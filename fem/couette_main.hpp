// `enduring couette CELL.prm (--law LAW.prm | --material maxwell) [-o OUT.h5] [--restart]
//  [--print-parameters]`: the Couette cell program (issue #6). Parameters, unit conversion,
// the time loop, the output files (HDF5 schema in fem/README.md, CSV, VTU/PVTU + .pvd) and
// checkpoints: OUT.h5.ckpt (HDF5: the driver's and the cell's scalars) with the mesh, velocity
// and quadrature-point states in OUT.h5.ckpt.mesh-N* (p::d::Triangulation::save), written every
// Output/Checkpoint interval and on SIGINT/SIGTERM (exit 128 + signal); --restart continues
// the run, a leftover checkpoint without --restart is refused (exit 2).
#pragma once

#include "common/params.hpp"
#include "common/units.hpp"
#include "fem/couette_cell.hpp"

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace enduring::fem {

/// Declares every entry of CELL.prm (documented, with ranges).
void declare_cell_parameters(params::Registry& r);

/// What couette_main resolved before any work: the cell in code units, the material, the
/// output settings and the unit system of the input (outputs are written in it).
struct CouetteRun {
  CellParameters cell;
  std::shared_ptr<const Material> material;
  bool si = false;
  units::SIScale scale;
  std::string output = "couette.h5";
  bool csv = true;
  std::vector<double> profile_times; ///< code units
  unsigned profile_points = 50;
  double profile_height = 0.5; ///< fraction of H
  double band_threshold = 0.1;
  unsigned field_interval = 0;        ///< steps between VTU outputs; 0: none
  double checkpoint_seconds = 600.0;  ///< wall-clock seconds between checkpoints; 0: signals only
  bool restart = false;               ///< --restart: continue from OUTPUT.ckpt
  std::uint64_t stop_after_steps = 0; ///< --stop-after-steps N (tests): act as if signalled
  std::string resolved_parameters;
  std::string identity; ///< resolved parameters + material (+ law): checked on restart
};

/// Parses the command line and the parameter files and validates everything; throws
/// InputError (one line: key, value, what is allowed) before any work.
CouetteRun resolve_couette(const std::vector<std::string>& args);

/// The subcommand. args exclude the program and subcommand names. Returns the exit code;
/// bad input throws InputError (the caller prints it and exits 2).
int couette_main(const std::vector<std::string>& args);

} // namespace enduring::fem
