// Case 03: the contact direction maps of Figs. 3-6 (README.md), from the linear model's
// shared steady-shear ensemble.
#include "validation/cases/drivers.hpp"
#include "validation/cases/support.hpp"

#include "common/hdf5.hpp"
#include "dem/stats/direction_grid.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <stdexcept>

namespace enduring::validation {

namespace {

using Grid = dem::stats::DirectionGrid;
constexpr std::size_t R = Grid::rows, C = Grid::columns;

struct Cell {
  std::size_t row, column;
};

/// Cells touching a direction on a cell edge or centre: the rows within half a cell of theta
/// and the columns within half a cell of phi (periodic).
std::vector<Cell> cells_at(double theta_deg, double phi_deg, double half_theta, double half_phi) {
  std::vector<Cell> out;
  for (std::size_t r = 0; r < R; ++r) {
    const double t = Grid::theta_centre(r) * 180 / M_PI;
    if (std::abs(t - theta_deg) > half_theta + 1e-9)
      continue;
    for (std::size_t c = 0; c < C; ++c) {
      double d = std::abs(Grid::phi_centre(c) * 180 / M_PI - phi_deg);
      d = std::min(d, 360 - d);
      if (d <= half_phi + 1e-9)
        out.push_back({r, c});
    }
  }
  return out;
}

/// Pooled density of a set of cells: contacts in them / (contacts in the group x solid angle).
double region(const std::vector<double>& s, const RawBlocks& raw, std::size_t g,
              const std::vector<Cell>& cells) {
  double n = 0, omega = 0;
  for (const auto& c : cells) {
    n += s[raw.offsets[0] + (g * R + c.row) * C + c.column];
    omega += Grid::solid_angle(c.row);
  }
  return n / (s[raw.offsets[1] + g] * omega);
}

} // namespace

Measurement stagnation_minus_compression_z(const std::string& file) {
  const RawBlocks raw = read_raw_blocks(file, {"dir", "dir_n"});
  auto stagnation = cells_at(90, 0, 5, 5), st2 = cells_at(90, 180, 5, 5);
  stagnation.insert(stagnation.end(), st2.begin(), st2.end());
  auto compression = cells_at(135, 0, 0, 5), pc2 = cells_at(45, 180, 0, 5);
  compression.insert(compression.end(), pc2.begin(), pc2.end());
  const Measurement d = jackknife(raw.blocks, [&](const std::vector<double>& s) {
    return region(s, raw, 0, stagnation) - region(s, raw, 0, compression);
  });
  return {d.value / d.error, 0};
}

CaseOutput run_direction_maps(const CaseContext& ctx) {
  const SteadyEnsemble ens = steady_ensemble(ctx, true, false);
  CaseOutput o;
  o.notes = ens.notes;
  const RawBlocks raw = read_raw_blocks(ens.linear, {"dir", "dir_n"});
  const h5::File f = h5::File::open_read(ens.linear);
  const auto groups = f.read<double>("age_statistics/directions/groups");
  const std::size_t G = groups.size() / 2;
  auto group_of = [&](double lo, double hi) {
    for (std::size_t g = 0; g < G; ++g)
      if (std::abs(groups[2 * g] - lo) < 1e-12 &&
          (std::isinf(hi) ? std::isinf(groups[2 * g + 1])
                          : std::abs(groups[2 * g + 1] - hi) < 1e-12))
        return g;
    throw std::runtime_error("direction age group " + std::to_string(lo) + ":" +
                             std::to_string(hi) + " missing from " + ens.linear);
  };
  const double inf = std::numeric_limits<double>::infinity();
  const std::size_t all = group_of(0, inf), young = group_of(0, 0.01), mid = group_of(2, 3),
                    old = group_of(4, inf);

  // Stagnation points (pi/2, 0) and (pi/2, pi): the four cells at each corner; principal
  // compression (3pi/4, 0) and (pi/4, pi): the two cells beside each (their row centre).
  auto stagnation = cells_at(90, 0, 5, 5), st2 = cells_at(90, 180, 5, 5);
  stagnation.insert(stagnation.end(), st2.begin(), st2.end());
  auto compression = cells_at(135, 0, 0, 5), pc2 = cells_at(45, 180, 0, 5);
  compression.insert(compression.end(), pc2.begin(), pc2.end());
  const Measurement d_sp = jackknife(raw.blocks, [&](const std::vector<double>& s) {
    return region(s, raw, all, stagnation) - region(s, raw, all, compression);
  });
  std::vector<double> total(raw.blocks[0].size(), 0.0);
  for (const auto& b : raw.blocks)
    for (std::size_t i = 0; i < b.size(); ++i)
      total[i] += b[i];
  o.values["all_stagnation_density"] = jackknife(
      raw.blocks, [&](const std::vector<double>& s) { return region(s, raw, all, stagnation); });
  o.values["all_compression_density"] = jackknife(
      raw.blocks, [&](const std::vector<double>& s) { return region(s, raw, all, compression); });
  o.values["stagnation_minus_compression_z"] = {d_sp.value / d_sp.error, 0};

  auto angle = [](double t1, double p1, double t2, double p2) {
    const double c = std::sin(t1) * std::sin(t2) * std::cos(p1 - p2) + std::cos(t1) * std::cos(t2);
    return std::acos(std::clamp(c, -1.0, 1.0)) * 180 / M_PI;
  };
  // The all-age maximum of the map smoothed over equal-area caps (pooled counts over the cells
  // whose centres lie within alpha of the cap's centre cell), and its angular distance from the
  // nearer stagnation point. alpha gives the cap the solid angle of a 3 x 3-cell window at the
  // equator. Until 2026-12-24 the window was 3 x 3 cells everywhere, whose solid angle shrinks
  // towards the poles: noisier there, so the maximum over unequal windows favoured the poles
  // (the quick tier's maximum at theta = 5 deg in sessions 1-11, README.md).
  double equator_window = 0;
  for (std::size_t r = R / 2 - 1; r <= R / 2 + 1; ++r)
    equator_window += 3 * Grid::solid_angle(r);
  const double alpha = std::acos(1.0 - equator_window / (2 * M_PI)) * 180 / M_PI;
  o.values["all_max_cap_radius_deg"] = {alpha, 0};
  double best = -1, best_t = 0, best_p = 0;
  for (std::size_t r = 0; r < R; ++r)
    for (std::size_t c = 0; c < C; ++c) {
      const double t0 = Grid::theta_centre(r), p0 = Grid::phi_centre(c);
      std::vector<Cell> cells;
      for (std::size_t rr = 0; rr < R; ++rr)
        for (std::size_t cc = 0; cc < C; ++cc)
          if (angle(t0, p0, Grid::theta_centre(rr), Grid::phi_centre(cc)) <= alpha + 1e-9)
            cells.push_back({rr, cc});
      const double v = region(total, raw, all, cells);
      if (v > best) {
        best = v;
        best_t = t0;
        best_p = p0;
      }
    }
  o.values["all_max_theta_deg"] = {best_t * 180 / M_PI, 0};
  o.values["all_max_phi_deg"] = {best_p * 180 / M_PI, 0};
  o.values["all_max_offset_from_stagnation_deg"] = {
      std::min(angle(best_t, best_p, M_PI / 2, 0), angle(best_t, best_p, M_PI / 2, M_PI)), 0};
  o.values["all_max_offset_from_compression_deg"] = {
      std::min(angle(best_t, best_p, 0.75 * M_PI, 0), angle(best_t, best_p, 0.25 * M_PI, M_PI)), 0};

  // Downwind (theta ~ 0.1 pi, phi ~ 0: the neighbour above and ahead, carried away by the
  // flow u = gamma_dot z e_x) against upwind (theta ~ 0.1 pi, phi ~ pi: above and behind,
  // carried towards the particle): rows 10..30 degrees, columns within 20 degrees.
  const auto down = cells_at(20, 0, 10, 20), up = cells_at(20, 180, 10, 20);
  auto asym = [&](std::size_t g, const std::string& name, double sign) {
    const Measurement d = jackknife(raw.blocks, [&](const std::vector<double>& s) {
      return sign * (region(s, raw, g, down) - region(s, raw, g, up));
    });
    o.values[name + "_z"] = {d.value / d.error, 0};
    o.values[name + "_difference"] = d;
  };
  asym(young, "young_downwind_over_upwind", 1.0);
  asym(mid, "age2to3_upwind_over_downwind", -1.0);
  asym(old, "age4up_upwind_over_downwind", -1.0);

  // The theta of the largest density along the expected meridian (phi within 20 degrees),
  // upper hemisphere, for each group: where the paper's local maxima sit (0.1 pi = 18 deg).
  auto meridian_peak = [&](std::size_t g, double phi) {
    double bv = -1, bt = 0;
    for (std::size_t r = 0; r < R / 2; ++r) {
      const auto cells = cells_at(Grid::theta_centre(r) * 180 / M_PI, phi, 0, 20);
      const double v = region(total, raw, g, cells);
      if (v > bv)
        bv = v, bt = Grid::theta_centre(r) * 180 / M_PI;
    }
    return bt;
  };
  o.values["young_peak_theta_deg_downwind"] = {meridian_peak(young, 0), 0};
  o.values["age2to3_peak_theta_deg_upwind"] = {meridian_peak(mid, 180), 0};
  o.values["age4up_peak_theta_deg_upwind"] = {meridian_peak(old, 180), 0};
  const Series n = read_dataset(ens.linear, "directions/contacts");
  for (std::size_t g = 0; g < G; ++g)
    o.values["contacts_sampled_group" + std::to_string(g)] = {n.value[g], n.error[g]};

  std::ofstream(ctx.work_dir / "runs.txt") << "linear " << ens.linear << "\n";
  o.notes.push_back("Regions pool the contacts of their cells; errors are delete-one-block "
                    "jackknife over the window's time blocks. Our theta, phi are the paper's: "
                    "theta from +z (the velocity gradient), phi from +x (the flow), u = gamma_dot "
                    "z e_x.");
  return o;
}

} // namespace enduring::validation
