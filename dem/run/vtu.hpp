// Particle snapshots for ParaView: one .vtu per snapshot (particles as points with radius,
// velocity, spin and the mean age of their contacts; contacts as lines with age and normal
// force) and a .pvd time record that lists them.
#pragma once

#include "dem/simulation.hpp"

#include <string>
#include <utility>
#include <vector>

namespace enduring::dem {

/// Writes FILE (ASCII VTU, written to FILE.part then renamed).
void write_vtu(const std::string& file, const Simulation& sim);
/// Writes the .pvd collection of (time, vtu file name) entries.
void write_pvd(const std::string& file, const std::vector<std::pair<double, std::string>>& entries);

} // namespace enduring::dem
