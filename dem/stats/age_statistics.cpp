#include "dem/stats/age_statistics.hpp"

#include "common/error.hpp"
#include "dem/simulation.hpp"
#include "dem/stats/direction_grid.hpp"
#include "dem/stats/jackknife.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace enduring::dem::stats {

namespace {

constexpr double inf = std::numeric_limits<double>::infinity();
const double nan = std::numeric_limits<double>::quiet_NaN();

/// The 15 independent components i <= j <= k <= l of the symmetric fourth-order fabric.
const std::array<std::array<int, 4>, 15>& fourth_order_indices() {
  static const std::array<std::array<int, 4>, 15> idx = [] {
    std::array<std::array<int, 4>, 15> out{};
    std::size_t m = 0;
    for (int i = 0; i < 3; ++i)
      for (int j = i; j < 3; ++j)
        for (int k = j; k < 3; ++k)
          for (int l = k; l < 3; ++l)
            out[m++] = {i, j, k, l};
    return out;
  }();
  return idx;
}

std::string fourth_order_names() {
  const char xyz[] = "xyz";
  std::string s;
  for (const auto& c : fourth_order_indices()) {
    if (!s.empty())
      s += ",";
    for (int a : c)
      s += xyz[a];
  }
  return s;
}

/// Adds the outer product a (x) b to a row-major 3x3 block at p.
void add_outer(double* p, const Vec3& a, const Vec3& b) {
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c)
      p[3 * r + c] += a[r] * b[c];
}

double overlap(double a0, double a1, double b0, double b1) {
  return std::max(0.0, std::min(a1, b1) - std::max(a0, b0));
}

/// Adds weight w spread uniformly over [a, a + r) to the histogram counts at base (r = 0: all
/// of it to the bin of a). Returns the part that fell into [0, young).
double add_uniform(double* base, const Binning& h, double a, double r, double young = 0.0) {
  const std::size_t n = h.bins();
  if (!(r > 0.0)) {
    if (const std::size_t i = h.bin(a); i < n)
      base[i] += 1.0;
    return a < young ? 1.0 : 0.0;
  }
  std::size_t i = a < h.lo ? (a + r > h.lo ? 0 : n) : h.bin(a);
  for (; i < n && h.edge[i] < a + r; ++i)
    base[i] += overlap(h.edge[i], h.edge[i + 1], a, a + r) / r;
  return overlap(0.0, young, a, a + r) / r;
}

/// The first bin whose upper edge is above x (bins below it do not meet [x, ...)).
std::size_t first_above(const Binning& h, double x) {
  return std::size_t(std::upper_bound(h.edge.begin() + 1, h.edge.end(), x) - h.edge.begin() - 1);
}

/// Cumulative distribution of the triangular density on (L - r, L + r) at x.
double triangle_cdf(double L, double r, double x) {
  const double u = (x - L) / r;
  if (u <= -1.0)
    return 0.0;
  if (u >= 1.0)
    return 1.0;
  return u <= 0.0 ? 0.5 * (1.0 + u) * (1.0 + u) : 1.0 - 0.5 * (1.0 - u) * (1.0 - u);
}

/// Adds one count spread triangularly over (L - r, L + r) (r = 0: to the bin of L).
void add_triangle(double* base, const Binning& h, double L, double r) {
  if (!(r > 0.0)) {
    if (const std::size_t i = h.bin(L); i < h.bins())
      base[i] += 1.0;
    return;
  }
  // The bins with edge(i + 1) <= L - r, which get nothing, skipped.
  for (std::size_t i = first_above(h, L - r); i < h.bins() && h.edge[i] < L + r; ++i)
    base[i] += triangle_cdf(L, r, h.edge[i + 1]) - triangle_cdf(L, r, h.edge[i]);
}

void bad(const std::string& key, double v, const std::string& allowed) {
  std::ostringstream s;
  s << v;
  throw InputError("Age statistics/" + key, s.str(), allowed);
}

} // namespace

void AgeStatisticsSettings::validate() const {
  if (!std::isfinite(window_start) || window_start < 0.0)
    bad("Window start", window_start, "a finite time >= 0");
  if (!(window_end > window_start) || !std::isfinite(window_end))
    bad("Window end", window_end, "a finite time > Window start");
  if (!(interval > 0.0) || interval > window_end - window_start)
    bad("Sampling interval", interval, "> 0 and at most the window length");
  if (blocks < 1 || blocks > 1000)
    bad("Blocks", blocks, "an integer in [1, 1000] (>= 2 for errors)");
  if (!(log_lo > 0.0) || !(log_hi > log_lo) || log_bins < 1)
    bad("Log binning", log_lo, "0 < lo < hi and at least one bin");
  if (!(linear_hi > 0.0) || linear_bins < 1)
    bad("Linear binning", linear_hi, "hi > 0 and at least one bin");
  for (const AgeGroup& g : direction_groups)
    if (!(g.lo >= 0.0) || !(g.hi > g.lo))
      bad("Direction age groups", g.lo, "pairs lo < hi with lo >= 0");
  if (!(tail_start >= 0.0) || !std::isfinite(tail_start))
    bad("Tail start", tail_start, "a finite age >= 0");
  for (double a : stress_ages)
    if (!(a > 0.0) || !std::isfinite(a))
      bad("Stress ages", a, "finite ages > 0");
  if (!(confidence > 0.0 && confidence < 1.0))
    bad("Confidence", confidence, "a probability in (0, 1)");
}

Binning::Binning(const Histogram& h)
    : log(h.scale() == Histogram::Scale::log), lo(h.lo()), hi(h.hi()),
      span(log ? std::log(h.hi() / h.lo()) : h.hi() - h.lo()), edge(h.size() + 1) {
  for (std::size_t i = 0; i <= h.size(); ++i)
    edge[i] = h.edge(i);
}

std::size_t Binning::bin(double x) const {
  if (!(x >= lo) || !(x < hi))
    return bins();
  const double f = log ? std::log(x / lo) / span : (x - lo) / span;
  return std::min(bins() - 1, static_cast<std::size_t>(f * double(bins())));
}

std::size_t AgeStatistics::Layout::add(const std::string& name, h5::Shape shape) {
  std::size_t n = 1;
  for (hsize_t d : shape)
    n *= d;
  fields.push_back({name, std::move(shape), size, n});
  size += n;
  return fields.back().offset;
}

AgeStatistics::AgeStatistics(AgeStatisticsSettings settings)
    // Validated before the histograms are built from it.
    : settings_((settings.validate(), std::move(settings))),
      log_(Histogram::Scale::log, settings_.log_lo, settings_.log_hi,
           std::size_t(settings_.log_bins)),
      lin_(Histogram::Scale::linear, 0.0, settings_.linear_hi, std::size_t(settings_.linear_bins)),
      log_bins_(log_), lin_bins_(lin_) {
  next_ = settings_.window_start;
}

void AgeStatistics::build_layout() {
  const hsize_t K = settings_.partition.size(), Ll = log_.size(), Ln = lin_.size(),
                G = settings_.direction_groups.size(), M = stress_ages_.size();
  Layout& l = layout_;
  l = Layout{};
  // contact samples
  o_.sample_volume = l.add("sample_volume", {1});
  o_.sampled = l.add("sampled", {1});
  o_.pg_log = l.add("pg_log", {Ll});
  o_.pg_lin = l.add("pg_lin", {Ln});
  o_.pg_young = l.add("pg_young", {1});
  o_.n = l.add("n", {K});
  o_.S = l.add("S", {K, 3, 3});
  o_.S_dashpot = l.add("S_dashpot", {K, 3, 3});
  o_.fn = l.add("fn", {K});
  o_.nn = l.add("nn", {K, 3, 3});
  o_.nnnn = l.add("nnnn", {K, 15});
  o_.S_older = l.add("S_older", {M, 3, 3});
  o_.dir = l.add("dir", {G, DirectionGrid::rows, DirectionGrid::columns});
  o_.dir_n = l.add("dir_n", {G});
  o_.tail_n = l.add("tail_n", {1});
  o_.tail_excess = l.add("tail_excess", {1});
  // events and exposure
  o_.volume_time = l.add("volume_time", {1});
  o_.particle_time = l.add("particle_time", {1});
  o_.formed = l.add("formed", {1});
  o_.broken = l.add("broken", {1});
  o_.breaks_with_state = l.add("breaks_with_state", {1});
  o_.pl_log = l.add("pl_log", {Ll});
  o_.pl_lin = l.add("pl_lin", {Ln});
  o_.breaks = l.add("breaks", {K});
  o_.exposure = l.add("exposure", {K});
  o_.S_broken = l.add("S_broken", {K, 3, 3});
  o_.tail_breaks = l.add("tail_breaks", {1});
  o_.tail_exposure = l.add("tail_exposure", {1});
  o_.life_sum = l.add("life_sum", {1});
  o_.life_log = l.add("life_log", {Ll});
  o_.life_lin = l.add("life_lin", {Ln});
  o_.life_young = l.add("life_young", {1});
  blocks_.assign(std::size_t(settings_.blocks), std::vector<double>(l.size, 0.0));
}

std::vector<std::string> AgeStatistics::raw_fields() const {
  std::vector<std::string> names;
  for (const auto& f : layout_.fields)
    names.push_back(f.name);
  return names;
}

// ------------------------------------------------------------------ time loop

void AgeStatistics::initialise(Simulation& sim) {
  const Observables o = sim.observables();
  initialise(o.volume, o.particles, sim.shear_rate());
  sim.add_observer(*this);
}

void AgeStatistics::evaluate(const Simulation& sim) {
  if (finished_ || !due(sim.time()))
    return;
  begin_sample(sim.time());
  sim.sample_contacts(*this);
  if (current_ >= settings_.window_end - 1e-9 * settings_.interval)
    finish();
}

void AgeStatistics::finish(const Simulation& sim) {
  if (finished_)
    return;
  if (!open_ || current_ != sim.time()) {
    begin_sample(sim.time());
    sim.sample_contacts(*this);
  }
  finish();
}

void AgeStatistics::initialise(double volume, std::size_t particles, double shear_rate) {
  if (!(volume > 0.0) || particles == 0)
    throw std::invalid_argument("AgeStatistics::initialise: volume and particles must be > 0");
  volume_ = volume;
  particles_ = particles;
  shear_rate_ = shear_rate;
  stress_ages_ = settings_.stress_ages;
  if (shear_rate > 0.0)
    stress_ages_.push_back(1.0 / shear_rate);
  build_layout();
  initialised_ = true;
}

bool AgeStatistics::due(double time) const {
  return initialised_ && !finished_ && time >= next_ - 1e-9 * settings_.interval;
}

std::size_t AgeStatistics::block_of(double time) const {
  const double len = (settings_.window_end - settings_.window_start) / settings_.blocks;
  const double f = std::floor((time - settings_.window_start) / len);
  return std::size_t(std::clamp(f, 0.0, double(settings_.blocks - 1)));
}

bool AgeStatistics::in_window(double time) const {
  return open_ && !finished_ && time > t0_;
}

void AgeStatistics::begin_sample(double time) {
  if (!initialised_ || finished_)
    throw std::logic_error("AgeStatistics::begin_sample: not initialised or already finished");
  const double tol = 1e-9 * settings_.interval;
  if (time < settings_.window_start - tol || (open_ && time < current_))
    throw std::logic_error("AgeStatistics::begin_sample: sample before the window or out of order");
  if (!open_)
    t0_ = time;
  open_ = true;
  current_ = time;
  current_block_ = block_of(time);
  survivor_births_.clear();
  blocks_[current_block_][o_.sample_volume] += volume_;
  ++instants_;
  next_ = settings_.window_start +
          (std::floor((time - settings_.window_start) / settings_.interval + 1e-9) + 1.0) *
              settings_.interval;
}

void AgeStatistics::sample(const ContactSample& c) {
  if (!open_ || finished_)
    throw std::logic_error("AgeStatistics::sample outside a sample (call begin_sample first)");
  std::vector<double>& s = blocks_[current_block_];
  const double age = std::max(0.0, current_ - c.birth_time);
  survivor_births_.push_back(c.birth_time);
  s[o_.sampled] += 1.0;
  const double r = settings_.age_resolution;
  s[o_.pg_young] += add_uniform(&s[o_.pg_log], log_bins_, age, r, settings_.log_lo);
  add_uniform(&s[o_.pg_lin], lin_bins_, age, r);

  const std::size_t k = settings_.partition.bin_of(age);
  const Vec3& n = c.normal;
  s[o_.n + k] += 1.0;
  add_outer(&s[o_.S + 9 * k], c.force, c.branch);
  add_outer(&s[o_.S_dashpot + 9 * k], -(c.fn_total - c.fn_spring) * n, c.branch);
  s[o_.fn + k] += std::abs(c.fn_total);
  add_outer(&s[o_.nn + 9 * k], n, n);
  // n_a n_b n_c n_d in the order of fourth_order_indices(), each product formed left to right,
  // ((n_a n_b) n_c) n_d, from shared partial products.
  {
    const double x = n.x(), y = n.y(), z = n.z();
    const double xx = x * x, xy = x * y, xz = x * z, yy = y * y, yz = y * z, zz = z * z;
    const double xxx = xx * x, xxy = xx * y, xxz = xx * z, xyy = xy * y, xyz = xy * z, xzz = xz * z,
                 yyy = yy * y, yyz = yy * z, yzz = yz * z, zzz = zz * z;
    const double q[15] = {xxx * x, xxx * y, xxx * z, xxy * y, xxy * z, xxz * z, xyy * y, xyy * z,
                          xyz * z, xzz * z, yyy * y, yyy * z, yyz * z, yzz * z, zzz * z};
    double* nnnn = &s[o_.nnnn + 15 * k];
    for (int m = 0; m < 15; ++m)
      nnnn[m] += q[m];
  }
  for (std::size_t m = 0; m < stress_ages_.size(); ++m)
    if (age >= stress_ages_[m])
      add_outer(&s[o_.S_older + 9 * m], c.force, c.branch);

  // Eq. 9: each contact counted on both particles, at n on i and at -n on j (the cells found
  // once, for the first group that holds the age).
  std::size_t cell_i = DirectionGrid::cells, cell_j = 0;
  for (std::size_t g = 0; g < settings_.direction_groups.size(); ++g) {
    const AgeGroup& grp = settings_.direction_groups[g];
    if (age >= grp.lo && age < grp.hi) {
      if (cell_i == DirectionGrid::cells) {
        cell_i = DirectionGrid::fast_cell(n);
        cell_j = DirectionGrid::fast_cell(-n);
      }
      const std::size_t base = o_.dir + g * DirectionGrid::cells;
      s[base + cell_i] += 1.0;
      s[base + cell_j] += 1.0;
      s[o_.dir_n + g] += 2.0;
    }
  }
  if (age >= settings_.tail_start) {
    s[o_.tail_n] += 1.0;
    s[o_.tail_excess] += age - settings_.tail_start;
  }
}

void AgeStatistics::formed(std::size_t, std::size_t, double, double time) {
  if (!in_window(time))
    return;
  blocks_[block_of(time)][o_.formed] += 1.0;
  last_event_ = std::max(last_event_, time);
}

void AgeStatistics::broken(std::size_t, std::size_t, double birth_time, double time) {
  add_break(birth_time, time);
}

void AgeStatistics::broken_with_state(const ContactSample& last, double time) {
  if (!in_window(time))
    return;
  add_break(last.birth_time, time);
  std::vector<double>& s = blocks_[block_of(time)];
  const std::size_t k = settings_.partition.bin_of(time - last.birth_time);
  add_outer(&s[o_.S_broken + 9 * k], last.force, last.branch);
  s[o_.breaks_with_state] += 1.0;
}

void AgeStatistics::add_break(double birth_time, double time) {
  if (!in_window(time))
    return;
  last_event_ = std::max(last_event_, time);
  std::vector<double>& s = blocks_[block_of(time)];
  const double life = time - birth_time;
  s[o_.broken] += 1.0;
  add_triangle(&s[o_.pl_log], log_bins_, life, settings_.age_resolution);
  add_triangle(&s[o_.pl_lin], lin_bins_, life, settings_.age_resolution);
  s[o_.breaks + settings_.partition.bin_of(life)] += 1.0;
  if (life >= settings_.tail_start)
    s[o_.tail_breaks] += 1.0;
  // Integrated Eq. 11: sum over breaks of |bin intersected with [0, L)| / (sum L) is the bin
  // average of P_g predicted from the life spans, (1 - F_L(a)) / <L>. The pieces go to the
  // blocks in which the contact had those ages, where its samples went, so that the jackknife
  // of measured - predicted keeps each contact's two contributions together.
  split_by_block(birth_time, birth_time, time, [&](std::vector<double>& x, double lo, double hi) {
    x[o_.life_sum] += hi - lo;
    // Only the bins that meet [lo, hi) (the others would add +0).
    const auto add_life = [&](const Binning& h, std::size_t field) {
      for (std::size_t i = first_above(h, lo); i < h.bins() && h.edge[i] < hi; ++i)
        x[field + i] += overlap(h.edge[i], h.edge[i + 1], lo, hi);
    };
    add_life(log_bins_, o_.life_log);
    add_life(lin_bins_, o_.life_lin);
    x[o_.life_young] += overlap(0.0, settings_.log_lo, lo, hi);
  });
  add_exposure(birth_time, std::max(t0_, birth_time), time);
}

template <class Add> void AgeStatistics::split_by_block(double b, double s, double e, Add&& add) {
  if (!(e > s))
    return;
  const double len = (settings_.window_end - settings_.window_start) / settings_.blocks;
  for (std::size_t blk = block_of(s); blk <= block_of(e); ++blk) {
    const double lo = blk == 0 ? -inf : settings_.window_start + double(blk) * len;
    const double hi =
        blk + 1 == blocks_.size() ? inf : settings_.window_start + double(blk + 1) * len;
    const double t_lo = std::max(s, lo), t_hi = std::min(e, hi);
    if (t_hi > t_lo)
      add(blocks_[blk], t_lo - b, t_hi - b);
  }
}

void AgeStatistics::add_exposure(double b, double s, double e) {
  const AgePartition& p = settings_.partition;
  split_by_block(b, s, e, [&](std::vector<double>& x, double a_lo, double a_hi) {
    for (std::size_t k = p.bin_of(a_lo); k < p.size() && p.lower(k) < a_hi; ++k)
      x[o_.exposure + k] += overlap(p.lower(k), p.upper(k), a_lo, a_hi);
    x[o_.tail_exposure] += overlap(settings_.tail_start, inf, a_lo, a_hi);
  });
}

void AgeStatistics::finish() {
  if (finished_)
    return;
  const double tol = 1e-9 * settings_.interval;
  if (!open_ || current_ < settings_.window_end - tol || last_event_ > current_)
    throw std::logic_error("AgeStatistics::finish: the last sample must close the window "
                           "(at or after Window end, after every counted event)");
  t1_ = current_;
  for (double b : survivor_births_)
    add_exposure(b, std::max(t0_, b), t1_);
  const double len = (settings_.window_end - settings_.window_start) / settings_.blocks;
  for (std::size_t blk = 0; blk < blocks_.size(); ++blk) {
    const double lo = blk == 0 ? t0_ : settings_.window_start + double(blk) * len;
    const double hi =
        blk + 1 == blocks_.size() ? t1_ : settings_.window_start + double(blk + 1) * len;
    const double dur = std::max(0.0, std::min(hi, t1_) - std::max(lo, t0_));
    blocks_[blk][o_.volume_time] += volume_ * dur;
    blocks_[blk][o_.particle_time] += double(particles_) * dur;
  }
  survivor_births_.clear();
  finished_ = true;
}

// ------------------------------------------------------------------ merging

void AgeStatistics::merge(const AgeStatistics& o) {
  const auto same = [](double a, double b) {
    return std::abs(a - b) <= 1e-9 * (1.0 + std::abs(a));
  };
  const AgeStatisticsSettings &a = settings_, &b = o.settings_;
  bool ok = finished_ && o.finished_ && a.partition == b.partition && a.blocks == b.blocks &&
            same(a.window_start, b.window_start) && same(a.window_end, b.window_end) &&
            same(a.interval, b.interval) && a.log_bins == b.log_bins && same(a.log_lo, b.log_lo) &&
            same(a.log_hi, b.log_hi) && a.linear_bins == b.linear_bins &&
            same(a.linear_hi, b.linear_hi) && same(a.tail_start, b.tail_start) &&
            same(a.age_resolution, b.age_resolution) && stress_ages_ == o.stress_ages_ &&
            instants_ == o.instants_ && same(t0_, o.t0_) && same(t1_, o.t1_) &&
            a.direction_groups.size() == b.direction_groups.size() &&
            layout_.size == o.layout_.size;
  for (std::size_t g = 0; ok && g < a.direction_groups.size(); ++g)
    ok = a.direction_groups[g].lo == b.direction_groups[g].lo &&
         a.direction_groups[g].hi == b.direction_groups[g].hi;
  if (!ok)
    throw std::invalid_argument("AgeStatistics::merge: replicas must be finished and have the "
                                "same settings, window and sample times");
  for (std::size_t blk = 0; blk < blocks_.size(); ++blk)
    for (std::size_t i = 0; i < layout_.size; ++i)
      blocks_[blk][i] += o.blocks_[blk][i];
  volume_ += o.volume_;
  particles_ += o.particles_;
  replicas_ += o.replicas_;
}

// ------------------------------------------------------------------ derived quantities

std::vector<Dataset> AgeStatistics::derive(const std::vector<double>& x) const {
  const std::size_t K = settings_.partition.size(), G = settings_.direction_groups.size(),
                    M = stress_ages_.size();
  std::vector<Dataset> out;
  // with_error marks the datasets that get jackknife errors in results().
  const auto put = [&](const std::string& name, h5::Shape shape, std::vector<double> v,
                       bool with_error, const std::string& meaning) {
    Dataset d{name, std::move(shape), std::move(v), {}, meaning};
    if (with_error)
      d.error.assign(d.value.size(), nan);
    out.push_back(std::move(d));
  };
  const auto ratio = [](double a, double b) { return b != 0.0 ? a / b : nan; };
  const auto at = [&](std::size_t off, std::size_t n) {
    return std::vector<double>(x.begin() + long(off), x.begin() + long(off + n));
  };
  const double sampled = x[o_.sampled], broken = x[o_.broken], sv = x[o_.sample_volume];
  const double mean_life = ratio(x[o_.life_sum], broken);
  // 1/tau_S needs the last stress of every break (broken_with_state); NaN otherwise.
  const bool all_states = x[o_.breaks_with_state] == broken;

  // ---- P_g and P_L on the presentation binnings; the integrated Eq. 11
  for (int lin = 0; lin < 2; ++lin) {
    const Histogram& h = lin ? lin_ : log_;
    const std::string tag = lin ? "linear" : "log";
    const std::size_t nb = h.size();
    std::vector<double> edges(nb + 1), pg(nb), pl(nb), meas(nb), pred(nb), diff(nb);
    for (std::size_t i = 0; i <= nb; ++i)
      edges[i] = h.edge(i);
    for (std::size_t i = 0; i < nb; ++i) {
      const double w = h.width(i);
      pg[i] = ratio(x[(lin ? o_.pg_lin : o_.pg_log) + i], sampled * w);
      pl[i] = ratio(x[(lin ? o_.pl_lin : o_.pl_log) + i], broken * w);
      meas[i] = pg[i] * mean_life;
      pred[i] = ratio(x[(lin ? o_.life_lin : o_.life_log) + i], broken * w);
      diff[i] = meas[i] - pred[i];
    }
    put("pg_" + tag + "/edges", {nb + 1}, edges, false, "bin edges (time)");
    put("pg_" + tag + "/density", {nb}, pg, true,
        "P_g(a): density of the ages of sampled contacts, normalised to 1 over all ages");
    put("pl_" + tag + "/density", {nb}, pl, true,
        "P_L(a): density of the life spans of the contacts that broke in the window");
    put("eq11_" + tag + "/measured", {nb}, meas, true, "P_g(a)/P_g(0) with P_g(0) = 1/<L>");
    put("eq11_" + tag + "/predicted", {nb}, pred, true,
        "bin average of 1 - F_L(a) from the life spans of the breaks");
    put("eq11_" + tag + "/difference", {nb}, diff, true,
        "measured - predicted (Eq. 11 integrated)");
  }
  put("eq11/pg0", {1}, {ratio(x[o_.pg_young], sampled * settings_.log_lo)}, true,
      "P_g averaged over [0, log lo)");
  put("eq11/pg0_predicted", {1}, {ratio(x[o_.life_young], x[o_.life_sum] * settings_.log_lo)}, true,
      "the same from the life spans (-> 1/<L>)");
  put("eq11/mean_life", {1}, {mean_life}, true, "<L>, mean life span of the breaks");

  // ---- the age spectrum on the age partition
  std::vector<double> n(K), frac(K), fn(K), rate(K), S(9 * K), Sd(9 * K), Ss(9 * K), So(9 * K),
      Sb(9 * K), itp(K), itx(K), f2(9 * K), f4(15 * K), Stot(9, 0.0);
  for (std::size_t k = 0; k < K; ++k) {
    const double cnt = x[o_.n + k];
    n[k] = ratio(cnt, sv);
    frac[k] = ratio(cnt, sampled);
    fn[k] = ratio(x[o_.fn + k], cnt);
    rate[k] = ratio(x[o_.breaks + k], x[o_.exposure + k]);
    for (std::size_t c = 0; c < 9; ++c) {
      S[9 * k + c] = ratio(x[o_.S + 9 * k + c], sv);
      Sd[9 * k + c] = ratio(x[o_.S_dashpot + 9 * k + c], sv);
      Ss[9 * k + c] = ratio(x[o_.S + 9 * k + c] - x[o_.S_dashpot + 9 * k + c], sv);
      Sb[9 * k + c] = all_states ? ratio(x[o_.S_broken + 9 * k + c], x[o_.volume_time]) : nan;
      f2[9 * k + c] = ratio(x[o_.nn + 9 * k + c], cnt);
      Stot[c] += S[9 * k + c];
    }
    for (std::size_t c = 0; c < 15; ++c)
      f4[15 * k + c] = ratio(x[o_.nnnn + 15 * k + c], cnt);
    const double tr = S[9 * k] + S[9 * k + 4] + S[9 * k + 8];
    const double trb = Sb[9 * k] + Sb[9 * k + 4] + Sb[9 * k + 8];
    itp[k] = ratio(trb, tr);
    itx[k] = ratio(Sb[9 * k + 2] + Sb[9 * k + 6], S[9 * k + 2] + S[9 * k + 6]);
  }
  for (std::size_t k = K; k-- > 0;)
    for (std::size_t c = 0; c < 9; ++c)
      So[9 * k + c] = S[9 * k + c] + (k + 1 < K ? So[9 * (k + 1) + c] : 0.0);
  const std::string per_bin = "per bin of the age partition; ";
  put("spectrum/n", {K}, n, true, per_bin + "contacts per volume (sum: n_c, Eq. 1)");
  put("spectrum/fraction", {K}, frac, true, per_bin + "fraction of the sampled contacts");
  put("spectrum/S", {K, 3, 3}, S, true,
      per_bin + "contact stress carried, (1/V) sum f (x) branch (Eq. 12; sum: the contact stress)");
  put("spectrum/S_spring", {K, 3, 3}, Ss, true,
      per_bin + "the part of S from the normal spring and the tangential force");
  put("spectrum/S_dashpot", {K, 3, 3}, Sd, true,
      per_bin + "the part of S from the normal dashpot (Eq. 8 second term; clipping included)");
  put("spectrum/S_older", {K, 3, 3}, So, true,
      "stress carried by the contacts older than the bin's lower edge");
  put("spectrum/total_S", {3, 3}, Stot, true, "the sum of spectrum/S: the mean contact stress");
  put("spectrum/mean_fn", {K}, fn, true, per_bin + "mean normal-force magnitude |F_n|");
  put("spectrum/breaks", {K}, at(o_.breaks, K), true, per_bin + "breaks in the window");
  put("spectrum/exposure", {K}, at(o_.exposure, K), true,
      per_bin + "exact contact-time spent in the bin during the window (summed over replicas)");
  put("spectrum/breakage_rate", {K}, rate, true,
      per_bin + "1/tau_g(a) = breaks / exposure (Eqs. 6-7)");
  put("spectrum/stress_breakage_rate", {K, 3, 3}, Sb, true,
      per_bin + "stress leaving the bin through breakage per unit time (last stress of breaks)");
  put("spectrum/inverse_tau_S_pressure", {K}, itp, true,
      per_bin + "1/tau_S(a) = tr(stress_breakage_rate) / tr(S)");
  put("spectrum/inverse_tau_S_xz", {K}, itx, true,
      per_bin + "1/tau_S(a) from the symmetric xz components");
  put("spectrum/fabric2", {K, 3, 3}, f2, true, per_bin + "<n (x) n>");
  put("spectrum/fabric4", {K, 15}, f4, true,
      per_bin + "<n n n n>, components i<=j<=k<=l: " + fourth_order_names());

  // ---- stress carried by contacts older than given ages
  std::vector<double> older(9 * M), fx(M), fp(M);
  const double tr_tot = Stot[0] + Stot[4] + Stot[8];
  for (std::size_t m = 0; m < M; ++m) {
    for (std::size_t c = 0; c < 9; ++c)
      older[9 * m + c] = ratio(x[o_.S_older + 9 * m + c], sv);
    fx[m] = ratio(older[9 * m + 2] + older[9 * m + 6], Stot[2] + Stot[6]);
    fp[m] = ratio(older[9 * m] + older[9 * m + 4] + older[9 * m + 8], tr_tot);
  }
  put("stress_older/ages", {M}, stress_ages_, false, "ages a (settings, then 1/gamma_dot)");
  put("stress_older/S", {M, 3, 3}, older, true, "contact stress carried by contacts older than a");
  put("stress_older/fraction_xz", {M}, fx, true, "its fraction of the shear stress (sym. xz)");
  put("stress_older/fraction_pressure", {M}, fp, true, "its fraction of the contact pressure");

  // ---- direction maps [P_d], Eq. 9
  std::vector<double> dens(G * DirectionGrid::cells), groups(2 * G), dn(G);
  for (std::size_t g = 0; g < G; ++g) {
    groups[2 * g] = settings_.direction_groups[g].lo;
    groups[2 * g + 1] = settings_.direction_groups[g].hi;
    dn[g] = 0.5 * x[o_.dir_n + g];
    for (std::size_t cell = 0; cell < DirectionGrid::cells; ++cell)
      dens[g * DirectionGrid::cells + cell] =
          ratio(x[o_.dir + g * DirectionGrid::cells + cell],
                x[o_.dir_n + g] * DirectionGrid::solid_angle(cell / DirectionGrid::columns));
  }
  put("directions/density", {G, DirectionGrid::rows, DirectionGrid::columns}, dens, true,
      "[P_d] per age group on 18 theta rows (from +z) x 36 phi columns (from +x), per solid angle");
  put("directions/groups", {G, 2}, groups, false, "age groups [lo, hi)");
  std::vector<double> theta(DirectionGrid::rows), phi(DirectionGrid::columns);
  for (std::size_t r = 0; r < theta.size(); ++r)
    theta[r] = DirectionGrid::theta_centre(r);
  for (std::size_t c = 0; c < phi.size(); ++c)
    phi[c] = DirectionGrid::phi_centre(c);
  put("directions/theta", {DirectionGrid::rows}, theta, false, "row centres, from +z (radians)");
  put("directions/phi", {DirectionGrid::columns}, phi, false, "column centres, from +x (radians)");
  put("directions/contacts", {G}, dn, true, "contacts sampled in each group");

  // ---- long-age tail, rates, counts
  put("tail/tau_g", {1}, {ratio(x[o_.tail_excess], x[o_.tail_n])}, true,
      "tau_g: mean excess age of sampled contacts older than Tail start (P_g ~ exp(-a/tau_g))");
  put("tail/tau_hazard", {1}, {ratio(x[o_.tail_exposure], x[o_.tail_breaks])}, true,
      "the same from the tail hazard: exposure / breaks beyond Tail start");
  const double fr = ratio(2.0 * x[o_.formed], x[o_.particle_time]);
  const double br = ratio(2.0 * broken, x[o_.particle_time]);
  put("rates/formation", {1}, {fr}, true, "contacts formed per particle per unit time, 2 F/(N T)");
  put("rates/breakage", {1}, {br}, true, "contacts broken per particle per unit time, 2 B/(N T)");
  put("rates/difference", {1}, {fr - br}, true, "formation - breakage (0 in a steady state)");
  put("counts/sampled", {1}, {sampled}, false, "contacts sampled (sum over samples)");
  put("counts/breaks", {1}, {broken}, false, "breaks in the window");
  put("counts/formed", {1}, {x[o_.formed]}, false, "formations in the window");
  put("counts/breaks_with_state", {1}, {x[o_.breaks_with_state]}, false,
      "breaks that carried their last stress (1/tau_S uses only these)");
  return out;
}

std::vector<Dataset> AgeStatistics::results() const {
  std::vector<double> total(layout_.size, 0.0);
  for (const auto& b : blocks_)
    for (std::size_t i = 0; i < total.size(); ++i)
      total[i] += b[i];
  std::vector<Dataset> out = derive(total);
  const auto flat = [this](const std::vector<double>& sums) {
    std::vector<double> v;
    for (const Dataset& d : derive(sums))
      if (!d.error.empty())
        v.insert(v.end(), d.value.begin(), d.value.end());
    return v;
  };
  const std::vector<double> err = jackknife_errors(blocks_, flat);
  std::size_t pos = 0;
  for (Dataset& d : out)
    if (!d.error.empty()) {
      std::copy(err.begin() + long(pos), err.begin() + long(pos + d.value.size()), d.error.begin());
      pos += d.value.size();
    }
  // Confidence intervals of the tail fits and c_s = tau_g gamma_dot (Eq. 23).
  const TailFit g = tail_fit(), h = tail_fit_hazard();
  out.push_back({"tail/tau_g_interval", {2}, {g.lo, g.hi}, {}, "confidence interval of tau_g"});
  out.push_back({"tail/c_s",
                 {3},
                 {g.c_s, g.c_s_lo, g.c_s_hi},
                 {},
                 "c_s = tau_g gamma_dot (Eq. 23): value, interval low, interval high"});
  out.push_back(
      {"tail/tau_hazard_interval", {2}, {h.lo, h.hi}, {}, "confidence interval of tau_hazard"});
  return out;
}

TailFit AgeStatistics::fit(std::size_t n_field, std::size_t value_field, bool hazard) const {
  std::vector<double> total(layout_.size, 0.0);
  for (const auto& b : blocks_)
    for (std::size_t i = 0; i < total.size(); ++i)
      total[i] += b[i];
  const auto tau = [&](const std::vector<double>& s) {
    return std::vector<double>{s[n_field] > 0 ? s[value_field] / s[n_field] : nan};
  };
  TailFit f;
  f.tau = tau(total)[0];
  f.error = jackknife_errors(blocks_, tau)[0];
  f.samples = total[hazard ? o_.tail_breaks : o_.tail_n];
  const double t = blocks_.size() > 1 ? student_t_quantile(0.5 + 0.5 * settings_.confidence,
                                                           int(blocks_.size()) - 1)
                                      : nan;
  f.lo = f.tau - t * f.error;
  f.hi = f.tau + t * f.error;
  f.c_s = f.tau * shear_rate_;
  f.c_s_lo = f.lo * shear_rate_;
  f.c_s_hi = f.hi * shear_rate_;
  return f;
}

TailFit AgeStatistics::tail_fit() const {
  return fit(o_.tail_n, o_.tail_excess, false);
}

TailFit AgeStatistics::tail_fit_hazard() const {
  return fit(o_.tail_breaks, o_.tail_exposure, true);
}

// ------------------------------------------------------------------ HDF5

void AgeStatistics::write(const h5::Location& where, const std::string& group) const {
  const h5::Location g = where.group(group);
  const AgeStatisticsSettings& s = settings_;
  g.attr("description", "contact-age statistics (issue 4; docs/hdf5.md)");
  g.attr("window_start", s.window_start);
  g.attr("window_end", s.window_end);
  g.attr("interval", s.interval);
  g.attr("blocks", s.blocks);
  g.attr("log_binning", std::vector<double>{s.log_lo, s.log_hi, double(s.log_bins)});
  g.attr("linear_binning", std::vector<double>{s.linear_hi, double(s.linear_bins)});
  std::vector<double> groups;
  for (const AgeGroup& a : s.direction_groups) {
    groups.push_back(a.lo);
    groups.push_back(a.hi);
  }
  g.attr("direction_groups", groups);
  g.attr("tail_start", s.tail_start);
  g.attr("stress_ages_input", s.stress_ages);
  g.attr("stress_ages", stress_ages_);
  g.attr("confidence", s.confidence);
  g.attr("age_resolution", s.age_resolution);
  g.attr("volume", volume_);
  g.attr("particles", std::int64_t(particles_));
  g.attr("replicas", replicas_);
  g.attr("shear_rate", shear_rate_);
  g.attr("t0", t0_);
  g.attr("t1", t1_);
  g.attr("sample_instants", std::int64_t(instants_));
  g.attr("finished", int(finished_));
  s.partition.write(g, "age_partition");
  const hsize_t B = blocks_.size();
  for (const auto& f : layout_.fields) {
    std::vector<double> data;
    data.reserve(B * f.size);
    for (const auto& b : blocks_)
      data.insert(data.end(), b.begin() + long(f.offset), b.begin() + long(f.offset + f.size));
    h5::Shape shape{B};
    shape.insert(shape.end(), f.shape.begin(), f.shape.end());
    g.write("raw/" + f.name, data, shape);
  }
  // Each dataset's meaning is an attribute of its group, named after the dataset.
  for (const Dataset& d : results()) {
    g.write(d.name, d.value, d.shape);
    if (!d.error.empty())
      g.write(d.name + "_error", d.error, d.shape);
    const std::size_t slash = d.name.rfind('/');
    g.group(d.name.substr(0, slash)).attr(d.name.substr(slash + 1), d.meaning);
  }
  g.open_group("spectrum")
      .attr("note", "n and S form an AgeTotals group (common/age_partition.hpp)");
}

AgeStatistics AgeStatistics::read(const h5::Location& where, const std::string& group) {
  const h5::Location g = where.open_group(group);
  AgeStatisticsSettings s;
  s.window_start = g.attr_double("window_start");
  s.window_end = g.attr_double("window_end");
  s.interval = g.attr_double("interval");
  s.blocks = int(g.attr_int("blocks"));
  const auto lg = g.attr_vector("log_binning"), ln = g.attr_vector("linear_binning");
  s.log_lo = lg.at(0);
  s.log_hi = lg.at(1);
  s.log_bins = int(lg.at(2));
  s.linear_hi = ln.at(0);
  s.linear_bins = int(ln.at(1));
  const auto groups = g.attr_vector("direction_groups");
  s.direction_groups.clear();
  for (std::size_t i = 0; i + 1 < groups.size(); i += 2)
    s.direction_groups.push_back({groups[i], groups[i + 1]});
  s.tail_start = g.attr_double("tail_start");
  s.stress_ages = g.attr_vector("stress_ages_input");
  s.confidence = g.attr_double("confidence");
  s.age_resolution = g.has_attr("age_resolution") ? g.attr_double("age_resolution") : 0.0;
  s.partition = AgePartition::read(g, "age_partition");
  AgeStatistics a(s);
  a.volume_ = g.attr_double("volume");
  a.particles_ = std::size_t(g.attr_int("particles"));
  a.replicas_ = int(g.attr_int("replicas"));
  a.shear_rate_ = g.attr_double("shear_rate");
  a.t0_ = g.attr_double("t0");
  a.t1_ = g.attr_double("t1");
  a.current_ = a.t1_;
  a.instants_ = std::size_t(g.attr_int("sample_instants"));
  a.finished_ = g.attr_int("finished") != 0;
  a.open_ = a.instants_ > 0;
  a.initialised_ = true;
  a.stress_ages_ = g.attr_vector("stress_ages");
  a.build_layout();
  for (const auto& f : a.layout_.fields) {
    h5::Shape shape;
    const auto data = g.read<double>("raw/" + f.name, &shape);
    if (shape.empty() || shape[0] != a.blocks_.size() || data.size() != a.blocks_.size() * f.size)
      throw h5::Error("HDF5: /" + group + "/raw/" + f.name + " has the wrong shape");
    for (std::size_t b = 0; b < a.blocks_.size(); ++b)
      std::copy(data.begin() + long(b * f.size), data.begin() + long((b + 1) * f.size),
                a.blocks_[b].begin() + long(f.offset));
  }
  return a;
}

} // namespace enduring::dem::stats
