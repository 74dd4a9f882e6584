// The SLLOD velocity-Verlet engine; see the design note in simulation.hpp.
//
// Energy balance. With f the force on a from b, v_ab the lab-frame relative velocity of the
// contact points (b relative to a) and V sigma_xz = sum_c f_x dz - sum m u_x u_z,
//   dK/dt = sum u.F + sum omega.T - gamma_dot sum m u_x u_z
//         = -sum_c f.(v_ab - gamma_dot dz e_x) - gamma_dot sum m u_x u_z
//         = -sum_c f.v_ab + V gamma_dot sigma_xz,
// and sum_c f.v_ab = dU/dt + dissipation rate (the contact laws' power split). Hence
//   d(K + U)/dt + dissipation rate = V gamma_dot sigma_xz.
// The SLLOD part is accumulated exactly in each kick (the kinetic-energy change of the
// -gamma_dot u_z e_x term with the kick's mean velocities); the contact part and the
// dissipation rates once per force evaluation.
#include "dem/simulation.hpp"

#include "common/error.hpp"
#include "common/units.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <type_traits>

#if ENDURING_DEM_X86
#include <immintrin.h>
#endif

namespace enduring::dem {

void Simulation::Tally::add(const Tally& o) {
  moment += o.moment;
  dashpot_moment += o.dashpot_moment;
  contacts += o.contacts;
  elastic_normal += o.elastic_normal;
  elastic_tangential += o.elastic_tangential;
  dissipated_normal += o.dissipated_normal;
  dissipated_tangential += o.dissipated_tangential;
  dissipated_sliding += o.dissipated_sliding;
  dissipated_breakage += o.dissipated_breakage;
  formed += o.formed;
  broken += o.broken;
}

namespace {

/// Linear model: the lightest, stiffest pair's damped collision time pi/omega_d, or 0 when
/// it cannot be computed (Hertz, overdamped).
double linear_collision_time(const ContactConfig& c, const System& s) {
  if (c.exponent != 1.0 || s.size() == 0)
    return 0.0;
  const double m_eff = 0.5 * *std::min_element(s.mass.begin(), s.mass.end());
  const double r_pair = *std::min_element(s.radius.begin(), s.radius.end());
  return damped_collision_time(c.kn / r_pair, m_eff, c.damping);
}

} // namespace

Simulation::Simulation(Config config, System system)
    : config_(std::move(config)), system_(std::move(system)), normal_(config_.contact),
      tangential_(config_.contact), search_(config_.skin), rng_(config_.seed) {
  config_.validate();
  const double tc = linear_collision_time(config_.contact, system_);
  if (tc > 0.0 && config_.dt > tc / 10.0) {
    std::ostringstream v, a;
    v << config_.dt;
    a << "at most t_c/10 = " << tc / 10.0 << " (binary collision time t_c = " << tc << ")";
    throw InputError("Numerics/Time step", v.str(), a.str());
  }
  allocate_buffers();
  system_.box.set_strain(strain());
  for (Vec3& x : system_.position)
    system_.box.wrap(x);
  rebuild_list();
  fill_hot();
  // Contacts overlapping at t = 0 are born at t = 0; their formation events are kept as bare
  // pairs (a dense start has one per contact) and delivered before those of the first step.
  initial_evaluation_ = true;
  compute_forces(false);
  initial_evaluation_ = false;
  table_.for_each_active([&](std::size_t i, std::size_t j, const StoredContact&, const Vec3*) {
    initial_formed_.emplace_back(ContactTable::Index(i), ContactTable::Index(j));
  });
}

Simulation::Simulation(Config config, const Checkpoint& c)
    : config_(std::move(config)), system_(c.system), normal_(config_.contact),
      tangential_(config_.contact), search_(config_.skin), steps_(c.steps) {
  config_.validate();
  allocate_buffers();
  std::vector<ContactTable::Index> offsets = c.offsets, partners = c.partners;
  table_.replace(offsets, partners, config_.threads);
  set_particle_constants();
  for (std::size_t k = 0; k < c.contacts.size(); ++k) {
    const std::size_t i = c.contact_i[k], j = c.contact_j[k];
    const ContactTable::Index* first = c.partners.data() + c.offsets[i];
    const ContactTable::Index* last = c.partners.data() + c.offsets[i + 1];
    const ContactTable::Index* it = std::lower_bound(first, last, ContactTable::Index(j));
    if (it == last || *it != j)
      throw std::logic_error("dem: checkpoint contact not in its pair list");
    const unsigned t = table_.owner(i);
    const std::size_t pair = std::size_t(it - c.partners.data());
    const ContactState& st = c.contacts[k];
    StoredContact& e = table_.open(t, pair);
    e.birth_time = st.birth_time;
    e.spring = st.spring;
    e.branch = st.branch;
    e.fn_dashpot = st.fn_dashpot;
    if (table_.keeps_forces())
      table_.force(t, pair) = st.ft;
  }
  for (std::size_t i = 0; i < system_.size(); ++i) {
    acc_[0][i].f = c.force[i];
    acc_[0][i].t = c.torque[i];
  }
  peculiar_displacement_ = c.peculiar_displacement; // kick_drift() recomputes max_peculiar_
  search_.restore(c.neighbours);
  size_touch_buffers();
  last_ = c.last;
  ledger_ = c.ledger;
  formed_ = c.formed;
  broken_ = c.broken;
  std::istringstream(c.rng_state) >> rng_;
}

Simulation::Checkpoint Simulation::checkpoint() const {
  sync();
  Checkpoint c;
  c.steps = steps_;
  c.system = system_;
  c.offsets = table_.offsets();
  c.partners = table_.partners();
  table_.for_each_active(
      [&](std::size_t i, std::size_t j, const StoredContact& st, const Vec3* ft) {
        c.contact_i.push_back(ContactTable::Index(i));
        c.contact_j.push_back(ContactTable::Index(j));
        c.contacts.push_back(full_state(i, j, st, ft));
      });
  c.force.resize(system_.size());
  c.torque.resize(system_.size());
  for (std::size_t i = 0; i < system_.size(); ++i) {
    c.force[i] = acc_[0][i].f;
    c.torque[i] = acc_[0][i].t;
  }
  c.peculiar_displacement = peculiar_displacement_;
  c.neighbours = search_.state();
  c.last = contact_sums();
  c.last.moment(0, 2) = last_.moment(0, 2); // as summed by the pair loop (ledger, barostat)
  c.last.moment(2, 2) = last_.moment(2, 2);
  c.ledger = ledger_;
  c.formed = formed_;
  c.broken = broken_;
  std::ostringstream rng;
  rng << rng_;
  c.rng_state = rng.str();
  return c;
}

void Simulation::allocate_buffers() {
  pool_ = std::make_unique<ThreadPool>(config_.threads);
  table_.keep_forces(config_.contact.tangential_damping != 0.0);
  const std::size_t n = system_.size();
  hot_.resize(n);
  kernel::Acc zero;
  zero.f = zero.t = Vec3::Zero();
  zero.pad0 = zero.pad1 = 0.0;
  acc_.assign(config_.threads, std::vector<kernel::Acc>(n, zero));
  acc_ptr_.clear();
  for (std::vector<kernel::Acc>& a : acc_)
    acc_ptr_.push_back(a.data());
  tallies_.resize(config_.threads);
  partial_.resize(config_.threads);
  events_.resize(config_.threads);
  touch_.resize(config_.threads);
  peculiar_displacement_.assign(n, Vec3::Zero());
}

double Simulation::shear_rate_at(double t) const {
  const Schedule& s = config_.shear;
  if (s.segments().empty() || t > s.end_time())
    return 0.0;
  return s.value(t);
}

double Simulation::strain_at(double t) const {
  const Schedule& s = config_.shear;
  if (s.segments().empty())
    return config_.initial_strain;
  return config_.initial_strain + s.integral(std::min(t, s.end_time()));
}

void Simulation::step() {
  if (config_.barostat.enabled) {
    sync(); // the barostat reads the velocities; its kicks use the step's eps_dot_z
    strain_rate_z_ = barostat_rate();
  }
  kick_drift(); // with the last step's second half kick, if pending
  update_neighbours();
  compute_forces(true);
  kick_pending_ = true; // the second half kick: in the next kick_drift, or sync()
  perturb();
  notify_observers();
}

// Config::barostat: the box's z strain rate for the coming step from sigma_zz now (contact
// part of the last evaluation plus the kinetic part of the current velocities).
double Simulation::barostat_rate() const {
  const BarostatConfig& b = config_.barostat;
  double mu2 = 0.0;
  for (std::size_t i = 0; i < system_.size(); ++i)
    mu2 += system_.mass[i] * system_.velocity[i].z() * system_.velocity[i].z();
  const double szz = (last_.moment(2, 2) - mu2) / system_.box.volume();
  const double error = std::clamp((b.target_szz - szz) / std::abs(b.target_szz), -1.0, 1.0);
  return error / b.relaxation_time;
}

void Simulation::advance_to(double t) {
  while (time() < t - 1e-6 * config_.dt)
    step();
}

namespace {

/// Box::wrap for a particle that moved by much less than a box length since it was inside.
inline void wrap_near(const Box& box, Vec3& x) {
  const Vec3& L = box.length;
  if (x.z() >= 0.5 * L.z()) {
    x.z() -= L.z();
    x.x() -= box.le_offset;
  } else if (x.z() < -0.5 * L.z()) {
    x.z() += L.z();
    x.x() += box.le_offset;
  }
  while (x.x() >= 0.5 * L.x())
    x.x() -= L.x();
  while (x.x() < -0.5 * L.x())
    x.x() += L.x();
  if (x.y() >= 0.5 * L.y())
    x.y() -= L.y();
  else if (x.y() < -0.5 * L.y())
    x.y() += L.y();
}

#if ENDURING_DEM_X86
/// kick_drift's common pass (a pending kick, no barostat) with the Vec3 arithmetic in AVX
/// registers (four lanes: the fourth holds a record's scalar and is kept by a blend). The
/// operations and their order are the scalar pass's (no FMA), so the result is bitwise the
/// same; the per-particle pass is instruction-bound in scalar code (spills), not memory-bound.
struct KickDriftAvx {
  kernel::Hot* hot;
  kernel::Acc* acc;
  kernel::Acc* const* bufs;
  const std::size_t* firsts;
  unsigned threads;
  Vec3* position;
  Vec3* displacement;
  const double* mass;
  Box box;
  double h, dt, rate0, rate1, dg;
};

struct KickDriftSums {
  double work = 0.0, work_kick = 0.0, max2 = 0.0;
};

__attribute__((target("avx2"))) KickDriftSums kick_drift_avx2(const KickDriftAvx& a,
                                                              std::size_t begin, std::size_t end) {
  double work = 0.0, work_kick = 0.0, max2 = 0.0;
  const double h = a.h, dt = a.dt, rate0 = a.rate0, rate1 = a.rate1, dg = a.dg;
  const Box box = a.box;
  const __m256d zero = _mm256_setzero_pd(), vdt = _mm256_set1_pd(dt);
  kernel::Hot* hot = a.hot;
  kernel::Acc* acc = a.acc;
  for (std::size_t i = begin; i < end; ++i) {
    kernel::Hot& e = hot[i];
    const double hm = h * e.inv_mass, hi = h * e.inv_inertia, m = a.mass[i];
    const __m256d vhm = _mm256_set1_pd(hm), vhi = _mm256_set1_pd(hi);
    __m256d f = _mm256_load_pd(acc[i].f.data()), t = _mm256_load_pd(acc[i].t.data());
    for (unsigned s = 1; s < a.threads && a.firsts[s] <= i; ++s) {
      kernel::Acc& o = a.bufs[s][i];
      f = _mm256_add_pd(f, _mm256_load_pd(o.f.data()));
      t = _mm256_add_pd(t, _mm256_load_pd(o.t.data()));
      _mm256_store_pd(o.f.data(), zero);
      _mm256_store_pd(o.t.data(), zero);
    }
    const __m256d hf = _mm256_mul_pd(vhm, f), ht = _mm256_mul_pd(vhi, t);
    // The deferred kick: u = half + hm f, then the SLLOD term on x.
    const __m256d half = _mm256_load_pd(e.u.data()), w0 = _mm256_load_pd(e.w.data());
    __m256d u = _mm256_add_pd(half, hf);
    const double half_x = _mm256_cvtsd_f64(half);
    const double half_z = _mm_cvtsd_f64(_mm256_extractf128_pd(half, 1));
    double ux = _mm256_cvtsd_f64(u), uzv = _mm_cvtsd_f64(_mm256_extractf128_pd(u, 1));
    double uz = 0.5 * (half_z + uzv);
    ux -= h * rate0 * uz;
    work_kick -= m * 0.5 * (half_x + ux) * rate0 * uz * h;
    u = _mm256_blend_pd(u, _mm256_set1_pd(ux), 0x1);
    __m256d w = _mm256_add_pd(w0, ht);
    // This step's half kick.
    const double old_x = ux, old_z = uzv;
    u = _mm256_add_pd(u, hf);
    ux = _mm256_cvtsd_f64(u);
    uzv = _mm_cvtsd_f64(_mm256_extractf128_pd(u, 1));
    uz = 0.5 * (old_z + uzv);
    ux -= h * rate0 * uz;
    work -= m * 0.5 * (old_x + ux) * rate0 * uz * h;
    u = _mm256_blend_pd(u, _mm256_set1_pd(ux), 0x1);
    w = _mm256_add_pd(w, ht);
    // Drift.
    alignas(32) double d[4];
    _mm256_store_pd(d, _mm256_mul_pd(u, vdt));
    Vec3 x = a.position[i];
    const double z_mid = x.z() + 0.5 * d[2];
    x.x() += d[0];
    x.y() += d[1];
    x.z() += d[2];
    x.x() += z_mid * dg;
    wrap_near(box, x);
    Vec3 pd = a.displacement[i];
    pd.x() += d[0];
    pd.y() += d[1];
    pd.z() += d[2];
    max2 = std::max(max2, pd.squaredNorm());
    a.position[i] = x;
    a.displacement[i] = pd;
    // The records: the half-step u, w and the predicted up, wp (fourth lanes kept).
    __m256d up = _mm256_add_pd(u, hf);
    const double upz = _mm_cvtsd_f64(_mm256_extractf128_pd(up, 1));
    const double upx = _mm256_cvtsd_f64(up) - h * rate1 * upz;
    up = _mm256_blend_pd(up, _mm256_set1_pd(upx), 0x1);
    const __m256d wp = _mm256_add_pd(w, ht);
    _mm256_store_pd(e.u.data(), _mm256_blend_pd(u, half, 0x8));
    _mm256_store_pd(e.w.data(), _mm256_blend_pd(w, w0, 0x8));
    _mm256_store_pd(e.up.data(), _mm256_blend_pd(up, _mm256_load_pd(e.up.data()), 0x8));
    _mm256_store_pd(e.wp.data(), _mm256_blend_pd(wp, _mm256_load_pd(e.wp.data()), 0x8));
    _mm256_store_pd(acc[i].f.data(), zero);
    _mm256_store_pd(acc[i].t.data(), zero);
  }
  return {work, work_kick, max2};
}
#endif

} // namespace

// The first pass of a step, fused: if pending, the last step's second half kick (kick(): the
// per-thread force buffers summed, u += dt/2 (F/m - gamma_dot u_z e_x) from the half-step
// velocities in hot_, the same arithmetic); half kick u += dt/2 (F/m - gamma_dot u_z e_x),
// omega += dt/2 T/I; drift x += u dt + z_mid (strain(t+dt) - strain(t)) e_x, wrap; the
// velocities predicted for t + dt with the forces of t (second-order dashpots); the pair
// loop's particle data (the half-step u, w: System's velocities are left stale until sync());
// zero force buffer 0 for the evaluation.
void Simulation::kick_drift() {
  const double dt = config_.dt;
  const double h = 0.5 * dt;
  const double t0 = time();
  const double rate0 = shear_rate_at(t0), rate1 = shear_rate_at(t0 + dt);
  const double dg = strain_at(t0 + dt) - strain_at(t0);
  ++steps_;
  // Barostat: the box height and the particles' z scale by lambda over the step.
  const double ez = strain_rate_z_;
  const bool baro = config_.barostat.enabled;
  const double lambda = baro ? std::exp(ez * dt) : 1.0;
  if (baro) {
    // The Lees–Edwards offset grows by L_z dgamma (continuous while L_z changes).
    Box& box = system_.box;
    const double lz_mid = 0.5 * (1.0 + lambda) * box.length.z();
    box.set_offset(box.le_offset + lz_mid * dg);
    box.length.z() *= lambda;
  } else {
    system_.box.set_strain(strain());
  }
  const double baro_den = 1.0 / (1.0 + h * ez), baro_num = 1.0 - h * ez;
  const unsigned nt = config_.threads;
  // A pending kick never meets the barostat (step() syncs first).
  const bool pending = kick_pending_ && !baro;
  // The particle loop, with the barostat's terms and the pending kick compiled in or out.
  auto pass = [&](auto barostat, auto with_kick, unsigned t) {
    constexpr bool Baro = decltype(barostat)::value;
    constexpr bool Kick = decltype(with_kick)::value;
    static_assert(!(Baro && Kick), "the barostat syncs before the step");
    double work = 0.0, work_z = 0.0, max2 = 0.0, work_kick = 0.0;
    kernel::Acc* acc = acc_[0].data();
    kernel::Hot* hot = hot_.data();
    Vec3* velocity = system_.velocity.data();
    Vec3* spin = system_.spin.data();
    Vec3* position = system_.position.data();
    Vec3* displacement = peculiar_displacement_.data();
    const double* mass = system_.mass.data();
    // The other threads' force buffers and the thread ranges, out of the loop.
    kernel::Acc* const* bufs = acc_ptr_.data();
    const std::size_t* firsts = table_.ranges_data();
    // Locals (not references into the closure or the box), so that the stores cannot force
    // reloads.
    const Box box = system_.box;
    const double h_ = h, dt_ = dt, rate0_ = rate0, rate1_ = rate1, dg_ = dg, ez_ = ez,
                 lambda_ = lambda, num_ = baro_num, den_ = baro_den;
    const std::size_t n = system_.size();
    const std::size_t end = ThreadPool::begin(n, t + 1, nt);
    for (std::size_t i = ThreadPool::begin(n, t, nt); i < end; ++i) {
      kernel::Hot& e = hot[i];
      Vec3 u, w;
      const double hm = h_ * e.inv_mass, hi = h_ * e.inv_inertia;
      if constexpr (Kick) {
        // kick(), the same arithmetic, without the store to System.
        for (unsigned s = 1; s < nt && firsts[s] <= i; ++s) {
          kernel::Acc& o = bufs[s][i];
          acc[i].f += o.f;
          acc[i].t += o.t;
          o.f = o.t = Vec3::Zero();
        }
        const Vec3 half = e.u;
        u = half + hm * acc[i].f;
        const double uz = 0.5 * (half.z() + u.z());
        u.x() -= h_ * rate0_ * uz; // SLLOD: -gamma_dot u_z e_x
        work_kick -= mass[i] * 0.5 * (half.x() + u.x()) * rate0_ * uz * h_;
        w = e.w + hi * acc[i].t;
      } else {
        u = velocity[i];
        w = spin[i];
      }
      const Vec3 old = u;
      const Vec3 fi = acc[i].f, ti = acc[i].t;
      u += hm * fi;
      if constexpr (Baro) { // SLLOD: -eps_dot_z u_z e_z, the kick's mean u_z (implicit, exact work)
        u.z() = (old.z() * num_ + hm * fi.z()) * den_;
        const double uzm = 0.5 * (old.z() + u.z());
        work_z -= mass[i] * uzm * uzm * ez_ * h_;
      }
      const double uz = 0.5 * (old.z() + u.z());
      u.x() -= h_ * rate0_ * uz; // SLLOD: -gamma_dot u_z e_x
      work -= mass[i] * 0.5 * (old.x() + u.x()) * rate0_ * uz * h_;
      w += hi * ti;

      Vec3 x = position[i];
      const Vec3 d = u * dt_;
      const double z_mid = x.z() + 0.5 * d.z();
      x += d;
      x.x() += z_mid * dg_; // streaming velocity gamma_dot z e_x over the step
      if constexpr (Baro)
        x.z() *= lambda_; // streaming velocity eps_dot_z z e_z (about the box centre)
      wrap_near(box, x);
      const Vec3 pd = displacement[i] + d;
      max2 = std::max(max2, pd.squaredNorm());
      position[i] = x;
      displacement[i] = pd;

      e.u = u;
      e.w = w;
      e.up = u + hm * fi;
      if constexpr (Baro)
        e.up.z() -= h_ * ez_ * e.up.z();
      e.up.x() -= h_ * rate1_ * e.up.z();
      e.wp = w + hi * ti;
      acc[i].f = Vec3::Zero();
      acc[i].t = Vec3::Zero();
    }
    partial_[t].work = work;
    partial_[t].work_z = work_z;
    partial_[t].max2 = max2;
    partial_[t].work_kick = work_kick;
  };
#if ENDURING_DEM_X86
  const KickDriftAvx avx{hot_.data(),
                         acc_[0].data(),
                         acc_ptr_.data(),
                         table_.ranges_data(),
                         nt,
                         system_.position.data(),
                         peculiar_displacement_.data(),
                         system_.mass.data(),
                         system_.box,
                         h,
                         dt,
                         rate0,
                         rate1,
                         dg};
#endif
  pool_->run([&](unsigned t) {
    if (baro)
      pass(std::true_type{}, std::false_type{}, t);
#if ENDURING_DEM_X86
    else if (pending && avx2_particles_) {
      const std::size_t n = system_.size();
      const KickDriftSums r =
          kick_drift_avx2(avx, ThreadPool::begin(n, t, nt), ThreadPool::begin(n, t + 1, nt));
      partial_[t].work = r.work;
      partial_[t].work_z = 0.0;
      partial_[t].max2 = r.max2;
      partial_[t].work_kick = r.work_kick;
    }
#endif
    else if (pending)
      pass(std::false_type{}, std::true_type{}, t);
    else
      pass(std::false_type{}, std::false_type{}, t);
  });
  if (pending) { // the kick's work first, as with a separate pass
    for (unsigned t = 0; t < nt; ++t)
      ledger_.work_kinetic += partial_[t].work_kick;
    kick_pending_ = false;
  }
  double max2 = 0.0;
  for (unsigned t = 0; t < nt; ++t) {
    ledger_.work_kinetic += partial_[t].work;
    ledger_.work_barostat += partial_[t].work_z;
    max2 = std::max(max2, partial_[t].max2);
  }
  max_peculiar_ = std::sqrt(max2);
}

// The deferred second half kick (sync()): from the half-step velocities and spins in hot_
// into System; with several threads it first sums the per-thread force buffers into buffer 0
// in thread order (and clears them for the next evaluation).
void Simulation::kick() {
  const double h = 0.5 * config_.dt;
  const double rate = shear_rate();
  kernel::Acc* acc = acc_[0].data();
  const unsigned nt = config_.threads;
  const double ez = strain_rate_z_;
  const bool baro = config_.barostat.enabled;
  const double baro_den = 1.0 / (1.0 + h * ez), baro_num = 1.0 - h * ez;
  auto pass = [&](auto barostat, unsigned t) {
    constexpr bool Baro = decltype(barostat)::value;
    double work = 0.0, work_z = 0.0;
    const kernel::Hot* hot = hot_.data();
    Vec3* velocity = system_.velocity.data();
    Vec3* spin = system_.spin.data();
    const double* mass = system_.mass.data();
    kernel::Acc* const* bufs = acc_ptr_.data();
    const std::size_t* firsts = table_.ranges_data();
    // Locals, so that the stores cannot force reloads.
    const double h_ = h, rate_ = rate, ez_ = ez, num_ = baro_num, den_ = baro_den;
    const std::size_t n = system_.size();
    const std::size_t end = ThreadPool::begin(n, t + 1, nt);
    for (std::size_t i = ThreadPool::begin(n, t, nt); i < end; ++i) {
      for (unsigned s = 1; s < nt && firsts[s] <= i; ++s) {
        kernel::Acc& o = bufs[s][i];
        acc[i].f += o.f;
        acc[i].t += o.t;
        o.f = o.t = Vec3::Zero();
      }
      const Vec3 fi = acc[i].f;
      const double hm = h_ * hot[i].inv_mass, m = mass[i];
      const Vec3 old = hot[i].u;
      Vec3 u = old + hm * fi;
      if constexpr (Baro) {
        u.z() = (old.z() * num_ + hm * fi.z()) * den_;
        const double uzm = 0.5 * (old.z() + u.z());
        work_z -= m * uzm * uzm * ez_ * h_;
      }
      const double uz = 0.5 * (old.z() + u.z());
      u.x() -= h_ * rate_ * uz; // SLLOD: -gamma_dot u_z e_x
      work -= m * 0.5 * (old.x() + u.x()) * rate_ * uz * h_;
      velocity[i] = u;
      spin[i] = hot[i].w + (h_ * hot[i].inv_inertia) * acc[i].t;
    }
    partial_[t].work = work;
    partial_[t].work_z = work_z;
  };
  pool_->run([&](unsigned t) {
    if (baro)
      pass(std::true_type{}, t);
    else
      pass(std::false_type{}, t);
  });
  for (unsigned t = 0; t < nt; ++t) {
    ledger_.work_kinetic += partial_[t].work;
    ledger_.work_barostat += partial_[t].work_z;
  }
  kick_pending_ = false;
}

/// The pair loop's data at a state between steps (construction): velocities are both the
/// half-step and the predicted ones.
void Simulation::fill_hot() {
  for (std::size_t i = 0; i < system_.size(); ++i) {
    kernel::Hot& e = hot_[i];
    e.u = e.up = system_.velocity[i];
    e.w = e.wp = system_.spin[i];
  }
  for (unsigned t = 0; t < config_.threads; ++t)
    for (kernel::Acc& a : acc_[t])
      a.f = a.t = Vec3::Zero();
}

void Simulation::update_neighbours() {
  if (search_.stale(max_peculiar_, strain(), system_.box.length.z()))
    rebuild_list();
}

void Simulation::rebuild_list() {
  search_.build(system_, strain(), spare_offsets_, spare_partners_);
  table_.replace(spare_offsets_, spare_partners_, config_.threads);
  std::fill(peculiar_displacement_.begin(), peculiar_displacement_.end(), Vec3::Zero());
  max_peculiar_ = 0.0;
  size_touch_buffers();
  set_particle_constants();
}

void Simulation::set_particle_constants() {
  for (std::size_t i = 0; i < system_.size(); ++i) {
    kernel::Hot& e = hot_[i];
    e.radius = system_.radius[i];
    e.inv_radius = 1.0 / system_.radius[i];
    e.inv_mass = 1.0 / system_.mass[i];
    e.inv_inertia = 1.0 / system_.inertia[i];
  }
}

void Simulation::size_touch_buffers() {
  // A chunk is evaluated once it holds touch_chunk_ contacts; it may overshoot by a group of
  // eight pairs (AVX-512 scan) and a scalar group of four.
  for (std::vector<kernel::Touch>& t : touch_)
    t.resize(touch_chunk_ + 12);
  pair_first_.resize(table_.pairs());
  for (std::size_t i = 0; i < table_.particles(); ++i)
    std::fill(pair_first_.begin() + table_.begin(i), pair_first_.begin() + table_.end(i),
              std::uint32_t(i));
}

void Simulation::compute_forces(bool accumulate) {
  const double rate = shear_rate();
  const unsigned nt = config_.threads;
  const ContactConfig& cc = config_.contact;
  const bool dashpot = cc.tangential_damping != 0.0;
  kernel::Params p;
  p.rate = config_.streaming_in_relative_velocity ? rate : 0.0;
  p.rate_z = strain_rate_z_;
  p.dt = config_.dt;
  p.half_dt = 0.5 * config_.dt;
  p.kt_ratio_kn = cc.kt_ratio * cc.kn;
  p.mu = cc.mu;
  p.eta = cc.tangential_damping;
  p.kn = normal_.kn();
  p.damping = normal_.damping();
  p.hertz = normal_.hertz();
  p.forbid_tension = normal_.forbids_tension();
  pool_->run([&](unsigned t) {
#if ENDURING_DEM_X86
    if (avx2_) {
      pair_loop_avx2(t, p, dashpot);
      return;
    }
#endif
    if (dashpot)
      pair_loop<true, false>(t, p);
    else
      pair_loop<false, false>(t, p);
  });
  // With several threads the per-thread buffers are summed (in thread order) by the kick that
  // follows; outside a step (construction) here.
  if (nt > 1 && !accumulate) {
    const std::size_t n = system_.size();
    for (std::size_t i = 0; i < n; ++i)
      for (unsigned s = 1; s < nt && table_.first(s) <= i; ++s) {
        acc_[0][i].f += acc_[s][i].f;
        acc_[0][i].t += acc_[s][i].t;
        acc_[s][i].f = acc_[s][i].t = Vec3::Zero();
      }
  }
  last_ = tallies_[0];
  for (unsigned t = 1; t < nt; ++t)
    last_.add(tallies_[t]);
  for (const std::vector<Event>& e : events_)
    pending_.insert(pending_.end(), e.begin(), e.end());
  formed_ += last_.formed;
  broken_ += last_.broken;
  if (accumulate) {
    const double dt = config_.dt;
    ledger_.work_contact += dt * rate * last_.moment(0, 2);
    ledger_.work_barostat += dt * strain_rate_z_ * last_.moment(2, 2);
    ledger_.dissipated_normal += last_.dissipated_normal;
    ledger_.dissipated_tangential += last_.dissipated_tangential;
    ledger_.dissipated_sliding += last_.dissipated_sliding;
    ledger_.dissipated_breakage += last_.dissipated_breakage;
  }
}

// One force evaluation over the pairs of this thread. Pass 1, per particle i: the Lees–Edwards
// minimum image and the overlap test of every listed partner j, the touching pairs collected
// without a branch on the (unpredictable) test; contacts that form are opened and those that
// break closed here (rare: a well-predicted branch), events in order of (i, j). Pass 2, per
// chunk of particles: the collected contacts evaluated by the kernel (pair_kernel.hpp; four
// at a time with Simd). Thread t writes forces only to particles >= first(t).
template <bool Dashpot, bool Simd>
ENDURING_DEM_INLINE void Simulation::pair_loop(unsigned thread, const kernel::Params& p) {
  kernel::Acc* acc = acc_[thread].data();
  const std::size_t first = table_.first(thread), last = table_.first(thread + 1);
  // Buffer 0 was cleared by kick_drift, the others by the last kick (or at construction).
  Tally& y = tallies_[thread];
  y = Tally{};
  std::vector<Event>& events = events_[thread];
  events.clear();

  const Box& box = system_.box;
  const kernel::Hot* hot = hot_.data();
  const Vec3* position = system_.position.data();
  const double* radius = system_.radius.data();
  const double now = time();
  const double kt_ratio_kn = p.kt_ratio_kn;
  kernel::Sums sums;
  std::size_t contacts = 0;

  // Locals, so that the stores into the arrays cannot force reloads.
  const double lx = box.length.x(), ly = box.length.y(), lz = box.length.z();
  const double hx = 0.5 * lx, hy = 0.5 * ly, hz = 0.5 * lz, offset = box.le_offset;
  const ContactTable::Index* partners = table_.partners().data();
  const ContactTable::Index* offsets = table_.offsets_data();
  const std::int32_t* slots = table_.slots(); // reloaded after open/close
  kernel::Touch* touching = touch_[thread].data();
  std::size_t m = 0;
  auto evaluate = [&] {
    Vec3* force_pool = Dashpot ? table_.force_pool(thread) : nullptr;
    const PoolView pool = table_.pool_view(thread);
    std::size_t c = 0;
#if ENDURING_DEM_X86
    if constexpr (Simd && !Dashpot) {
      if (avx512_)
        c = kernel::contacts_avx512(p, hot, acc, pool, touching, m, sums);
      c += kernel::contacts_avx2(p, hot, acc, pool, touching + c, m - c, sums);
    }
#endif
    for (; c < m; ++c)
      kernel::contact<Dashpot>(p, hot, acc, pool, force_pool, touching[c], sums);
    contacts += m;
    m = 0;
  };
  // One pair k of particle i = pair_first_[k] (the scalar path: groups with an event, the
  // tail, the portable build).
  const std::uint32_t* pair_first = pair_first_.data();
  auto one_pair = [&](std::size_t k) {
    const std::size_t i = pair_first[k], j = partners[k];
    // Box::minimum_image_inside with the box in registers.
    Vec3 d = position[j] - position[i];
    if (d.z() > hz) {
      d.z() -= lz;
      d.x() -= offset;
    } else if (d.z() < -hz) {
      d.z() += lz;
      d.x() += offset;
    }
    while (d.x() > hx)
      d.x() -= lx;
    while (d.x() < -hx)
      d.x() += lx;
    if (d.y() > hy)
      d.y() -= ly;
    else if (d.y() < -hy)
      d.y() += ly;
    const double rsum = radius[i] + radius[j];
    const double r2 = d.squaredNorm();
    const bool touch = r2 < rsum * rsum;
    const std::int32_t slot = slots[k];
    kernel::Touch& e = touching[m];
    e.d = d;
    e.r2 = r2;
    e.i = std::uint32_t(i);
    e.j = std::uint32_t(j);
    e.slot = std::uint32_t(slot);
    if (touch != (slot >= 0)) {
      if (touch) { // a new contact, born now with a zero spring
        table_.open(thread, k).birth_time = now;
        e.slot = std::uint32_t(table_.slot(k));
        ++y.formed;
        if (!initial_evaluation_)
          events.push_back({true, ContactTable::Index(i), ContactTable::Index(j), now, now, {}});
      } else {
        const StoredContact* st = table_.contact(thread, k);
        const double inv_rpair = 0.5 * (hot[i].inv_radius + hot[j].inv_radius);
        ++y.broken;
        y.dissipated_breakage += 0.5 * kt_ratio_kn * inv_rpair * st->spring.squaredNorm();
        events.push_back({false, ContactTable::Index(i), ContactTable::Index(j), st->birth_time,
                          now,
                          last_sample(i, j, *st, Dashpot ? &table_.force(thread, k) : nullptr)});
        table_.close(thread, k);
      }
      slots = table_.slots();
    }
    m += touch;
  };
#if ENDURING_DEM_X86
  kernel::PairScan scan_data;
  if constexpr (Simd) {
    scan_data.position = system_.position.data()->data();
    scan_data.radius = radius;
    scan_data.first = pair_first;
    scan_data.second = partners;
    scan_data.lx = lx;
    scan_data.ly = ly;
    scan_data.lz = lz;
    scan_data.offset = offset;
  }
#endif
  const std::size_t k_end = offsets[last];
  for (std::size_t k = offsets[first]; k < k_end;) {
#if ENDURING_DEM_X86
    if constexpr (Simd) {
      scan_data.slots = slots;
      if (avx512_)
        k = kernel::touches_avx512(scan_data, k, k_end, touching, m, touch_chunk_);
      k = kernel::touches_avx2(scan_data, k, k_end, touching, m, touch_chunk_);
    }
#endif
    // A group with an event, the tail (or everything, portable).
    for (const std::size_t group_end = std::min<std::size_t>(k + 4, k_end); k < group_end; ++k)
      one_pair(k);
    if (m >= touch_chunk_)
      evaluate();
  }
  evaluate();
  y.moment(0, 2) = sums.moment_xz;
  y.moment(2, 2) = sums.moment_zz;
  y.contacts = contacts;
  y.dissipated_normal = sums.dissipated_normal;
  y.dissipated_tangential = sums.dissipated_tangential;
  y.dissipated_sliding = sums.dissipated_sliding;
}

#if ENDURING_DEM_X86
// The same loop compiled for AVX2 with the four-lane kernel, chosen at run time where the
// processor has it (with a tangential dashpot: the portable kernel, compiled for AVX2).
__attribute__((target("avx2,fma"))) void
Simulation::pair_loop_avx2(unsigned thread, const kernel::Params& p, bool dashpot) {
  if (dashpot)
    pair_loop<true, false>(thread, p);
  else
    pair_loop<false, true>(thread, p);
}
#endif

void Simulation::allow_simd(bool on) {
#if ENDURING_DEM_X86
  avx2_ = on && cpu_has_avx2();
  avx512_ = on && cpu_has_avx512();
#endif
  allow_simd_particle_pass(on);
}

void Simulation::allow_simd_particle_pass(bool on) {
#if ENDURING_DEM_X86
  avx2_particles_ = on && __builtin_cpu_supports("avx2");
#else
  (void)on;
#endif
}

void Simulation::allow_avx512(bool on) {
#if ENDURING_DEM_X86
  avx512_ = on && avx2_ && cpu_has_avx512();
#else
  (void)on;
#endif
}

Simulation::Tally Simulation::contact_sums() const {
  Tally y = last_;
  y.moment = y.dashpot_moment = Mat3::Zero();
  y.elastic_normal = y.elastic_tangential = 0.0;
  const double hertz = config_.contact.exponent != 1.0;
  table_.for_each_active([&](std::size_t i, std::size_t j, const StoredContact& st,
                             const Vec3* ft) {
    const ContactSample c = last_sample(i, j, st, ft);
    y.moment += c.force * c.branch.transpose();
    y.dashpot_moment -= (c.fn_total - c.fn_spring) * c.normal * c.branch.transpose();
    y.elastic_normal += (hertz ? 0.4 : 0.5) * c.fn_spring * c.overlap;
    const double inv_rpair = 0.5 * (hot_[i].inv_radius + hot_[j].inv_radius);
    y.elastic_tangential +=
        0.5 * config_.contact.kt_ratio * config_.contact.kn * inv_rpair * st.spring.squaredNorm();
  });
  return y;
}

void Simulation::perturb() {
  const Schedule& sched = config_.shear;
  const double t = time();
  if (sched.segments().empty() || t > sched.end_time())
    return;
  const ScheduleState state = sched.at(t);
  const std::size_t n = system_.size();
  if (!state.perturbed || n < 2)
    return;
  sync(); // the kicks change the velocities after the step's second half kick
  const Segment& seg = sched.segments()[state.segment];
  std::poisson_distribution<long> count(seg.kick_rate * double(n) * config_.dt);
  std::uniform_int_distribution<std::size_t> pick(0, n - 1);
  std::normal_distribution<double> g(0.0, 1.0);
  for (long k = count(rng_); k > 0; --k) {
    const std::size_t i = pick(rng_), j = pick(rng_);
    const Vec3 dir = Vec3(g(rng_), g(rng_), g(rng_)).normalized();
    if (i == j)
      continue;
    Vec3& ui = system_.velocity[i];
    Vec3& uj = system_.velocity[j];
    const double mi = system_.mass[i], mj = system_.mass[j];
    const double before = 0.5 * (mi * ui.squaredNorm() + mj * uj.squaredNorm());
    const Vec3 impulse = mi * seg.amplitude * dir;
    ui += impulse / mi;
    uj -= impulse / mj;
    ledger_.work_perturbation += 0.5 * (mi * ui.squaredNorm() + mj * uj.squaredNorm()) - before;
  }
}

void Simulation::notify_observers() {
  if (!initial_formed_.empty()) {
    const double t0 = double(steps_ - 1) * config_.dt;
    for (const auto& [i, j] : initial_formed_)
      for (ContactObserver* o : observers_)
        o->formed(i, j, t0, t0);
    std::vector<std::pair<ContactTable::Index, ContactTable::Index>>().swap(initial_formed_);
  }
  for (const Event& e : pending_)
    for (ContactObserver* o : observers_) {
      if (e.formed)
        o->formed(e.i, e.j, e.birth_time, e.time);
      else
        o->broken_with_state(e.last, e.time);
    }
  pending_.clear();
  if (pending_.capacity() > 4096) // after a burst: give the memory back
    std::vector<Event>().swap(pending_);
}

Observables Simulation::observables() const {
  sync();
  Observables o;
  o.time = time();
  o.strain = strain();
  o.shear_rate = shear_rate();
  o.volume = system_.box.volume();
  o.particles = system_.size();
  const Tally y = contact_sums();
  o.contacts = last_.contacts;
  o.coordination = o.particles ? 2.0 * double(o.contacts) / double(o.particles) : 0.0;
  o.stress.time = o.time;
  o.stress.contact = y.moment / o.volume;
  o.contact_dashpot = y.dashpot_moment / o.volume;
  for (std::size_t i = 0; i < system_.size(); ++i) {
    const Vec3& u = system_.velocity[i];
    o.stress.kinetic += kinetic_stress(system_.mass[i], u, o.volume);
    o.kinetic_translational += 0.5 * system_.mass[i] * u.squaredNorm();
    o.kinetic_rotational += 0.5 * system_.inertia[i] * system_.spin[i].squaredNorm();
  }
  o.elastic_normal = y.elastic_normal;
  o.elastic_tangential = y.elastic_tangential;
  o.ledger = ledger_;
  o.formed = formed_;
  o.broken = broken_;
  return o;
}

ContactState Simulation::full_state(std::size_t i, std::size_t j, const StoredContact& st,
                                    const Vec3* ft) const {
  ContactState c;
  c.birth_time = st.birth_time;
  c.spring = st.spring;
  c.branch = st.branch;
  c.fn_dashpot = st.fn_dashpot;
  const double inv_rpair = 0.5 * (hot_[i].inv_radius + hot_[j].inv_radius);
  const double overlap = system_.radius[i] + system_.radius[j] - st.branch.norm();
  c.fn_spring = normal_.with_inverse_radius(overlap, 0.0, inv_rpair).spring;
  c.fn_total = normal_.total(c.fn_spring, c.fn_dashpot);
  c.ft = ft ? *ft : Vec3(config_.contact.kt_ratio * config_.contact.kn * inv_rpair * st.spring);
  return c;
}

std::optional<ContactState> Simulation::contact_state(std::size_t i, std::size_t j) const {
  const StoredContact* st = table_.find(i, j);
  if (!st)
    return std::nullopt;
  return i < j ? full_state(i, j, *st, table_.find_force(i, j))
               : full_state(j, i, *st, table_.find_force(i, j));
}

ContactSample Simulation::last_sample(std::size_t i, std::size_t j, const StoredContact& stored,
                                      const Vec3* ft) const {
  // full_state()'s arithmetic, with |branch| taken once (every contact of a sample comes here).
  ContactSample c;
  c.i = i;
  c.j = j;
  c.birth_time = stored.birth_time;
  c.branch = stored.branch; // the minimum image at the last force evaluation
  const double r = c.branch.norm();
  c.normal = c.branch / r;
  c.overlap = system_.radius[i] + system_.radius[j] - r;
  const double inv_rpair = 0.5 * (hot_[i].inv_radius + hot_[j].inv_radius);
  c.fn_spring = normal_.with_inverse_radius(c.overlap, 0.0, inv_rpair).spring;
  c.fn_dashpot = stored.fn_dashpot;
  c.fn_total = normal_.total(c.fn_spring, c.fn_dashpot);
  c.tangential =
      ft ? *ft : Vec3(config_.contact.kt_ratio * config_.contact.kn * inv_rpair * stored.spring);
  c.spring = stored.spring;
  c.force = -c.fn_total * c.normal + c.tangential;
  return c;
}

void Simulation::sample_contacts(ContactObserver& observer) const {
  // Between steps the positions are those of the last force evaluation, so each contact's
  // stored state describes it now.
  table_.for_each_active([&](std::size_t i, std::size_t j, const StoredContact& st,
                             const Vec3* ft) { observer.sample(last_sample(i, j, st, ft)); });
}

} // namespace enduring::dem
