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

namespace enduring::dem {

void Simulation::Tally::add(const Tally& o) {
  moment += o.moment;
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
  compute_forces(false);
}

Simulation::Simulation(Config config, const Checkpoint& c)
    : config_(std::move(config)), system_(c.system), normal_(config_.contact),
      tangential_(config_.contact), search_(config_.skin), steps_(c.steps) {
  config_.validate();
  allocate_buffers();
  table_.replace(c.offsets, c.partners, config_.threads);
  for (std::size_t k = 0; k < c.contacts.size(); ++k) {
    const std::size_t i = c.contact_i[k], j = c.contact_j[k];
    const ContactTable::Index* first = c.partners.data() + c.offsets[i];
    const ContactTable::Index* last = c.partners.data() + c.offsets[i + 1];
    const ContactTable::Index* it = std::lower_bound(first, last, ContactTable::Index(j));
    if (it == last || *it != j)
      throw std::logic_error("dem: checkpoint contact not in its pair list");
    unsigned t = 0;
    while (table_.first(t + 1) <= i)
      ++t;
    table_.open(t, std::size_t(it - c.partners.data())) = c.contacts[k];
  }
  forces_[0] = c.force;
  torques_[0] = c.torque;
  peculiar_displacement_ = c.peculiar_displacement; // drift() recomputes max_peculiar_
  search_.restore(c.neighbours);
  last_ = c.last;
  ledger_ = c.ledger;
  formed_ = c.formed;
  broken_ = c.broken;
  std::istringstream(c.rng_state) >> rng_;
}

Simulation::Checkpoint Simulation::checkpoint() const {
  Checkpoint c;
  c.steps = steps_;
  c.system = system_;
  c.offsets = table_.offsets();
  c.partners = table_.partners();
  table_.for_each_active([&](std::size_t i, std::size_t j, const ContactState& st) {
    c.contact_i.push_back(ContactTable::Index(i));
    c.contact_j.push_back(ContactTable::Index(j));
    c.contacts.push_back(st);
  });
  c.force = forces_[0];
  c.torque = torques_[0];
  c.peculiar_displacement = peculiar_displacement_;
  c.neighbours = search_.state();
  c.last = last_;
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
  const std::size_t n = system_.size();
  predicted_velocity_ = system_.velocity;
  predicted_spin_ = system_.spin;
  forces_.assign(config_.threads, std::vector<Vec3>(n, Vec3::Zero()));
  torques_ = forces_;
  tallies_.resize(config_.threads);
  partial_.resize(config_.threads);
  events_.resize(config_.threads);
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
  half_kick();
  drift();
  update_neighbours();
  compute_forces(true);
  half_kick();
  perturb();
  notify_observers();
}

void Simulation::advance_to(double t) {
  while (time() < t - 1e-6 * config_.dt)
    step();
}

void Simulation::half_kick() {
  const double h = 0.5 * config_.dt;
  const double rate = shear_rate();
  const std::vector<Vec3>& f = forces_[0];
  const std::vector<Vec3>& tq = torques_[0];
  const std::size_t n = system_.size();
  const unsigned nt = config_.threads;
  pool_->run([&](unsigned t) {
    double work = 0.0;
    for (std::size_t i = ThreadPool::begin(n, t, nt); i < ThreadPool::begin(n, t + 1, nt); ++i) {
      Vec3& u = system_.velocity[i];
      const double m = system_.mass[i];
      const Vec3 old = u;
      u += (h / m) * f[i];
      const double uz = 0.5 * (old.z() + u.z());
      u.x() -= h * rate * uz; // SLLOD: -gamma_dot u_z e_x
      work -= m * 0.5 * (old.x() + u.x()) * rate * uz * h;
      system_.spin[i] += (h / system_.inertia[i]) * tq[i];
    }
    partial_[t] = work;
  });
  for (unsigned t = 0; t < nt; ++t)
    ledger_.work_kinetic += partial_[t];
}

void Simulation::drift() {
  const double dt = config_.dt;
  const double t0 = time();
  const double dg = strain_at(t0 + dt) - strain_at(t0);
  const double h = 0.5 * dt, rate = shear_rate_at(t0 + dt);
  ++steps_;
  system_.box.set_strain(strain());
  const std::size_t n = system_.size();
  const unsigned nt = config_.threads;
  pool_->run([&](unsigned t) {
    double max2 = 0.0;
    for (std::size_t i = ThreadPool::begin(n, t, nt); i < ThreadPool::begin(n, t + 1, nt); ++i) {
      Vec3& x = system_.position[i];
      const Vec3 d = system_.velocity[i] * dt;
      const double z_mid = x.z() + 0.5 * d.z();
      x += d;
      x.x() += z_mid * dg; // streaming velocity gamma_dot z e_x over the step
      system_.box.wrap(x);
      // Velocities predicted for t + dt with the forces of t (second-order dashpots).
      predicted_velocity_[i] = system_.velocity[i] + (h / system_.mass[i]) * forces_[0][i];
      predicted_velocity_[i].x() -= h * rate * predicted_velocity_[i].z();
      predicted_spin_[i] = system_.spin[i] + (h / system_.inertia[i]) * torques_[0][i];
      peculiar_displacement_[i] += d;
      max2 = std::max(max2, peculiar_displacement_[i].squaredNorm());
    }
    partial_[t] = max2;
  });
  max_peculiar_ = std::sqrt(*std::max_element(partial_.begin(), partial_.end()));
}

void Simulation::update_neighbours() {
  if (search_.stale(max_peculiar_, strain()))
    rebuild_list();
}

void Simulation::rebuild_list() {
  std::vector<ContactTable::Index> offsets, partners;
  search_.build(system_, strain(), offsets, partners);
  table_.replace(std::move(offsets), std::move(partners), config_.threads);
  peculiar_displacement_.assign(system_.size(), Vec3::Zero());
  max_peculiar_ = 0.0;
}

void Simulation::compute_forces(bool accumulate) {
  const double rate = shear_rate();
  const double stream_rate = config_.streaming_in_relative_velocity ? rate : 0.0;
  const unsigned nt = config_.threads;
  pool_->run([&](unsigned t) { pair_loop(t, stream_rate); });
  if (nt > 1) {
    const std::size_t n = system_.size();
    pool_->run([&](unsigned t) {
      for (std::size_t i = ThreadPool::begin(n, t, nt); i < ThreadPool::begin(n, t + 1, nt); ++i)
        for (unsigned s = 1; s < nt && table_.first(s) <= i; ++s) {
          forces_[0][i] += forces_[s][i];
          torques_[0][i] += torques_[s][i];
        }
    });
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
    ledger_.dissipated_normal += last_.dissipated_normal;
    ledger_.dissipated_tangential += last_.dissipated_tangential;
    ledger_.dissipated_sliding += last_.dissipated_sliding;
    ledger_.dissipated_breakage += last_.dissipated_breakage;
  }
}

void Simulation::pair_loop(unsigned thread, double rate) {
  std::vector<Vec3>& force = forces_[thread];
  std::vector<Vec3>& torque = torques_[thread];
  // Thread t writes only to particles >= first(t) (pairs i < j); the sum reads no more.
  const std::size_t first = table_.first(thread), last = table_.first(thread + 1);
  std::fill(force.begin() + std::ptrdiff_t(first), force.end(), Vec3::Zero());
  std::fill(torque.begin() + std::ptrdiff_t(first), torque.end(), Vec3::Zero());
  Tally& y = tallies_[thread];
  y = Tally{};
  std::vector<Event>& events = events_[thread];
  events.clear();

  const Box& box = system_.box;
  const std::vector<Vec3>& x = system_.position;
  const std::vector<Vec3>& u = system_.velocity;
  const std::vector<Vec3>& w = system_.spin;
  const std::vector<Vec3>& up = predicted_velocity_;
  const std::vector<Vec3>& wp = predicted_spin_;
  const std::vector<double>& radius = system_.radius;
  const double now = time();
  const double dt = config_.dt;

  for (std::size_t i = first; i < last; ++i) {
    for (ContactTable::Index k = table_.begin(i); k < table_.end(i); ++k) {
      const std::size_t j = table_.partner(k);
      ContactState* st = table_.contact(thread, k);
      const Vec3 d = box.minimum_image_inside(x[j] - x[i]);
      const double rsum = radius[i] + radius[j];
      const double r2 = d.squaredNorm();
      const double r_pair = 2.0 * radius[i] * radius[j] / rsum;
      if (r2 >= rsum * rsum) {
        if (st) {
          ++y.broken;
          y.dissipated_breakage += 0.5 * tangential_.stiffness(r_pair) * st->spring.squaredNorm();
          events.push_back({false, ContactTable::Index(i), ContactTable::Index(j), st->birth_time,
                            now, last_sample(i, j, *st)});
          table_.close(thread, k);
        }
        continue;
      }
      const double r = std::sqrt(r2);
      const Vec3 n = d / r;
      const double overlap = rsum - r;
      const double arm_i = radius[i] - 0.5 * overlap;
      const double arm_j = radius[j] - 0.5 * overlap;
      // Lab-frame relative velocity of the contact points, b = j relative to a = i: at the
      // half step (displacements, consistent with the drift) and predicted for now (dashpots).
      const Vec3 arms = arm_i * w[i] + arm_j * w[j];
      Vec3 v_half = u[j] - u[i] - arms.cross(n);
      v_half.x() += rate * d.z();
      Vec3 v = up[j] - up[i] - (arm_i * wp[i] + arm_j * wp[j]).cross(n);
      v.x() += rate * d.z();
      const double vr = v.dot(n);
      const Vec3 vt = v - vr * n;
      const Vec3 ds = (v_half - v_half.dot(n) * n) * dt;

      Vec3 s_old = Vec3::Zero(), f_old = Vec3::Zero();
      if (st) {
        const double twist = 0.5 * dt * (w[i] + w[j]).dot(n);
        s_old = carry_spring(st->spring, n, twist);
        f_old = carry_spring(st->ft, n, twist);
      } else {
        st = &table_.open(thread, k);
        st->birth_time = now;
        ++y.formed;
        events.push_back({true, ContactTable::Index(i), ContactTable::Index(j), now, now, {}});
      }
      const NormalForce fn = normal_(overlap, vr, r_pair); // Eq. 8
      const TangentialForce ft = tangential_(s_old, f_old, ds, vt, std::abs(fn.total), r_pair);
      const Vec3 f = -fn.total * n + ft.force; // on i from j

      force[i] += f;
      force[j] -= f;
      const Vec3 nf = n.cross(f);
      torque[i] += arm_i * nf;
      torque[j] += arm_j * nf;

      st->spring = ft.spring;
      st->fn_spring = fn.spring;
      st->fn_dashpot = fn.dashpot;
      st->fn_total = fn.total;
      st->ft = ft.force;
      st->branch = d;

      y.moment += f * d.transpose();
      ++y.contacts;
      y.elastic_normal += fn.elastic_energy;
      y.elastic_tangential += ft.elastic_energy;
      // Normal power not stored in the spring: (F_spring - F_used) v_r (= R_e v_r^2 unclipped).
      y.dissipated_normal += (fn.spring - fn.total) * vr * dt;
      y.dissipated_tangential += ft.dissipated_dashpot;
      y.dissipated_sliding += ft.dissipated_sliding;
    }
  }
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
  for (const Event& e : pending_)
    for (ContactObserver* o : observers_) {
      if (e.formed)
        o->formed(e.i, e.j, e.birth_time, e.time);
      else
        o->broken_with_state(e.last, e.time);
    }
  pending_.clear();
}

Observables Simulation::observables() const {
  Observables o;
  o.time = time();
  o.strain = strain();
  o.shear_rate = shear_rate();
  o.volume = system_.box.volume();
  o.particles = system_.size();
  o.contacts = last_.contacts;
  o.coordination = o.particles ? 2.0 * double(o.contacts) / double(o.particles) : 0.0;
  o.stress.time = o.time;
  o.stress.contact = last_.moment / o.volume;
  for (std::size_t i = 0; i < system_.size(); ++i) {
    const Vec3& u = system_.velocity[i];
    o.stress.kinetic += kinetic_stress(system_.mass[i], u, o.volume);
    o.kinetic_translational += 0.5 * system_.mass[i] * u.squaredNorm();
    o.kinetic_rotational += 0.5 * system_.inertia[i] * system_.spin[i].squaredNorm();
  }
  o.elastic_normal = last_.elastic_normal;
  o.elastic_tangential = last_.elastic_tangential;
  o.ledger = ledger_;
  o.formed = formed_;
  o.broken = broken_;
  return o;
}

ContactSample Simulation::last_sample(std::size_t i, std::size_t j, const ContactState& st) const {
  ContactSample c;
  c.i = i;
  c.j = j;
  c.birth_time = st.birth_time;
  c.branch = st.branch; // the minimum image at the last force evaluation
  const double r = c.branch.norm();
  c.normal = c.branch / r;
  c.overlap = system_.radius[i] + system_.radius[j] - r;
  c.fn_spring = st.fn_spring;
  c.fn_dashpot = st.fn_dashpot;
  c.fn_total = st.fn_total;
  c.tangential = st.ft;
  c.spring = st.spring;
  c.force = -st.fn_total * c.normal + st.ft;
  return c;
}

void Simulation::sample_contacts(ContactObserver& observer) const {
  // Between steps the positions are those of the last force evaluation, so each contact's
  // stored state describes it now.
  table_.for_each_active([&](std::size_t i, std::size_t j, const ContactState& st) {
    observer.sample(last_sample(i, j, st));
  });
}

} // namespace enduring::dem
