// Conservation laws, Lees–Edwards kinematics, frame covariance of the stress, determinism.
#include "common/error.hpp"
#include "dem/prepare.hpp"
#include "dem/simulation.hpp"
#include "helpers.hpp"

#include <gtest/gtest.h>

#include <cstring>
#include <random>

namespace enduring::dem {
namespace {

using test::steady_shear;

System sheared_fluid_start() {
  System s = fcc_lattice(4, 0.6);
  assign_random_velocities(s, 1.0, 3, 1.0);
  return s;
}

TEST(Momentum, PeculiarMomentumConservedWithFrictionUnderShear) {
  Config cfg;
  cfg.shear = steady_shear(1.0);
  Simulation sim(cfg, sheared_fluid_start());
  double scale = 0.0; // sum m |u|, the round-off scale
  for (int k = 0; k < 20000; ++k)
    sim.step();
  for (std::size_t i = 0; i < sim.system().size(); ++i)
    scale += sim.system().mass[i] * sim.system().velocity[i].norm();
  const Vec3 p = sim.system().momentum();
  std::printf("momentum after 2e4 sheared steps: |P| = %.3e (sum m|u| = %.3e), contacts %zu\n",
              p.norm(), scale, sim.observables().contacts);
  // SLLOD: dP/dt = sum F - gamma_dot P_z e_x with sum F = 0 pairwise, so P stays 0 up to the
  // round-off of 2e4 steps of sums.
  EXPECT_LT(p.norm(), 1e-11 * scale);
}

/// An isolated cluster (large box, no images within reach, no shear) with friction and
/// damping: orbital plus spin angular momentum about the origin.
Vec3 angular_momentum(const System& s) {
  Vec3 l = Vec3::Zero();
  for (std::size_t i = 0; i < s.size(); ++i)
    l += s.mass[i] * s.position[i].cross(s.velocity[i]) + s.inertia[i] * s.spin[i];
  return l;
}

TEST(Momentum, AngularMomentumOfIsolatedClusterConserved) {
  System s;
  s.box.length = Vec3::Constant(60.0);
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> uni(-1.0, 1.0);
  // 27 spheres on a loose cubic grid (spacing 2.05), random velocities towards the centre
  // and random spins, some unequal radii and masses.
  for (int i = -1; i <= 1; ++i)
    for (int j = -1; j <= 1; ++j)
      for (int k = -1; k <= 1; ++k) {
        const Vec3 x = 2.05 * Vec3(i, j, k);
        const double r = 0.9 + 0.1 * (uni(rng) + 1.0) * 0.5;
        s.add(x, -0.3 * x + 0.2 * Vec3(uni(rng), uni(rng), uni(rng)),
              2.0 * Vec3(uni(rng), uni(rng), uni(rng)), r, r * r * r);
      }
  Config cfg;
  cfg.dt = 5e-5;
  Simulation sim(cfg, s);
  const Vec3 l0 = angular_momentum(sim.system());
  double scale = 0.0;
  for (std::size_t i = 0; i < s.size(); ++i)
    scale +=
        s.mass[i] * s.position[i].norm() * s.velocity[i].norm() + s.inertia[i] * s.spin[i].norm();
  std::uint64_t formed = 0;
  for (int k = 0; k < 20000; ++k)
    sim.step();
  formed = sim.observables().formed;
  const Vec3 l1 = angular_momentum(sim.system());
  std::printf("angular momentum: |L0| = %.6e, |L1 - L0| = %.3e, contacts formed %llu\n", l0.norm(),
              (l1 - l0).norm(), static_cast<unsigned long long>(formed));
  ASSERT_GT(formed, 20u);
  // Forces act at the mid-overlap contact point for both particles, so pair forces conserve
  // L exactly and velocity Verlet's kicks and drifts conserve it too: round-off only. (With
  // torque arms R_a, R_b instead, each contact would change L at a rate (Delta/2) n x f_t.)
  EXPECT_LT((l1 - l0).norm(), 1e-12 * scale);
}

TEST(LeesEdwards, LoneParticleCrossingTheZFace) {
  Config cfg;
  const double rate = 0.5, L = 10.0;
  cfg.shear = steady_shear(rate);
  System s;
  s.box.length = Vec3::Constant(L);
  const Vec3 x0(1.0, 2.0, 0.5 * L - 0.3), u(0.1, 0.2, 1.0);
  s.add(x0, u, Vec3::Zero(), 1.0, 1.0);
  Simulation sim(cfg, s);
  const int steps = 5000; // t = 0.5: crosses the top face at t = 0.3
  for (int k = 0; k < steps; ++k)
    sim.step();
  const double t = sim.time();
  // SLLOD free flight is a straight line in the lab frame: lab velocity u + gamma_dot z e_x
  // constant, so the peculiar u_x falls by gamma_dot u_z t.
  const Vec3 lab(u.x() + rate * x0.z(), u.y(), u.z());
  const Vec3 unwrapped = x0 + lab * t;
  const double offset = L * rate * t; // L_z times the strain
  ASSERT_GT(unwrapped.z(), 0.5 * L);
  const Vec3& x = sim.system().position[0];
  EXPECT_NEAR(x.z(), unwrapped.z() - L, 1e-10);
  double expected_x = unwrapped.x() - offset;
  expected_x -= L * std::floor(expected_x / L + 0.5);
  EXPECT_NEAR(x.x(), expected_x, 1e-10);
  EXPECT_NEAR(x.y(), unwrapped.y(), 1e-10);
  // The peculiar velocity is continuous across the face; the lab velocity u + gamma_dot z e_x
  // of the wrapped particle is the unwrapped one minus gamma_dot L.
  const Vec3 up = sim.system().velocity[0];
  EXPECT_NEAR((up - Vec3(u.x() - rate * u.z() * t, u.y(), u.z())).norm(), 0.0, 1e-10);
  EXPECT_NEAR(lab.x() - (up.x() + rate * x.z()), rate * L, 1e-10);
}

/// A pair straddling the z face feels exactly the forces of the same pair in the interior
/// (same relative position and peculiar velocities): the Lees–Edwards image carries the
/// streaming velocity difference gamma_dot L_z.
TEST(LeesEdwards, PairAcrossTheFaceEqualsInteriorPair) {
  Config cfg;
  cfg.shear = steady_shear(2.0);
  const double L = 12.0;
  System s;
  s.box.length = Vec3::Constant(L);
  const Vec3 d(0.6, -0.3, 1.85), ua(0.3, -0.1, 0.2), ub(-0.2, 0.4, -0.5);
  s.add(Vec3(3.0, 1.0, 0.5 * L - 0.4), ua, Vec3(0, 1, 0), 1.0, 1.0);
  s.add(Vec3(3.0, 1.0, 0.5 * L - 0.4) + d, ub, Vec3(1, 0, 0), 1.0, 1.0);
  s.add(Vec3(-3.0, -3.0, -1.0), ua, Vec3(0, 1, 0), 1.0, 1.0);
  s.add(Vec3(-3.0, -3.0, -1.0) + d, ub, Vec3(1, 0, 0), 1.0, 1.0);
  Simulation sim(cfg, s);
  double max_force = 0.0;
  for (int k = 0; k < 20; ++k) { // the pairs bounce apart after about 25 steps
    sim.step();
    max_force = std::max(max_force, sim.force(2).norm());
    ASSERT_EQ(sim.observables().contacts, 2u);
    ASSERT_NEAR((sim.force(0) - sim.force(2)).norm(), 0.0, 1e-9 * sim.force(2).norm() + 1e-12);
    ASSERT_NEAR((sim.torque(1) - sim.torque(3)).norm(), 0.0, 1e-9 * sim.torque(3).norm() + 1e-12);
  }
  EXPECT_GT(max_force, 1.0);
}

/// Contact stress of a rotated configuration is Q sigma Q^T (isolated cluster, no shear).
TEST(Stress, RotatedConfigurationGivesRotatedStress) {
  const Mat3 q = rotation(Vec3(1, 2, 3).normalized(), 0.7);
  auto cluster = [&](const Mat3& rot) {
    System s;
    s.box.length = Vec3::Constant(40.0);
    std::mt19937_64 rng(9);
    std::uniform_real_distribution<double> uni(-1.0, 1.0);
    for (int i = 0; i < 2; ++i)
      for (int j = 0; j < 2; ++j)
        for (int k = 0; k < 2; ++k) {
          const Vec3 x = 1.98 * Vec3(i - 0.5, j - 0.5, k - 0.5);
          const Vec3 u = 0.3 * Vec3(uni(rng), uni(rng), uni(rng));
          const Vec3 w = Vec3(uni(rng), uni(rng), uni(rng));
          s.add(rot * x, rot * u, rot * w, 1.0, 1.0);
        }
    return s;
  };
  Config cfg;
  Simulation a(cfg, cluster(Mat3::Identity())), b(cfg, cluster(q));
  for (int k = 0; k < 20; ++k) { // within the first half of the collisions
    a.step();
    b.step();
  }
  const Mat3 sa = a.observables().stress.contact, sb = b.observables().stress.contact;
  EXPECT_GT(a.observables().contacts, 6u);
  EXPECT_GT((sa - sa.transpose()).norm(), 1e-6 * sa.norm()); // friction: not symmetric
  EXPECT_NEAR((q * sa * q.transpose() - sb).norm(), 0.0, 1e-9 * sa.norm());
  const Mat3 ka = a.observables().stress.kinetic, kb = b.observables().stress.kinetic;
  EXPECT_NEAR((q * ka * q.transpose() - kb).norm(), 0.0, 1e-9 * ka.norm());
}

/// Contact stress equals the sum over the sampled contacts of f_{a<-b} (x) (x_b - x_a) / V,
/// events balance the contact count, and a same-seed run is bitwise identical.
struct Counter : ContactObserver {
  std::uint64_t n_formed = 0, n_broken = 0;
  double min_life = 1e300;
  Mat3 moment = Mat3::Zero();
  void formed(std::size_t, std::size_t, double birth, double time) override {
    ++n_formed;
    EXPECT_EQ(birth, time);
  }
  void broken(std::size_t, std::size_t, double birth, double time) override {
    ++n_broken;
    min_life = std::min(min_life, time - birth);
  }
  void sample(const ContactSample& c) override { moment += c.force * c.branch.transpose(); }
};

TEST(Observers, EventsSamplesAndStressAgree) {
  Config cfg;
  cfg.shear = steady_shear(1.0);
  Simulation sim(cfg, sheared_fluid_start());
  Counter c;
  sim.add_observer(c);
  for (int k = 0; k < 5000; ++k)
    sim.step();
  const Observables o = sim.observables();
  EXPECT_EQ(c.n_formed, o.formed);
  EXPECT_EQ(c.n_broken, o.broken);
  EXPECT_EQ(o.formed - o.broken, o.contacts);
  EXPECT_EQ(sim.contacts().active(), o.contacts);
  EXPECT_GT(c.min_life, 0.0);
  sim.sample_contacts(c);
  EXPECT_NEAR((c.moment / o.volume - o.stress.contact).norm(), 0.0,
              1e-12 * o.stress.contact.norm());
  EXPECT_NEAR(o.coordination, 2.0 * double(o.contacts) / 256.0, 1e-15);
}

std::vector<double> run_state(unsigned threads, int steps) {
  Config cfg;
  cfg.shear = steady_shear(1.0);
  cfg.threads = threads;
  Simulation sim(cfg, sheared_fluid_start());
  for (int k = 0; k < steps; ++k)
    sim.step();
  std::vector<double> out;
  const System& s = sim.system();
  for (std::size_t i = 0; i < s.size(); ++i)
    for (const Vec3* v : {&s.position[i], &s.velocity[i], &s.spin[i]})
      out.insert(out.end(), v->data(), v->data() + 3);
  return out;
}

TEST(Determinism, SameSeedSameThreadCountIsBitwiseIdentical) {
  for (const unsigned threads : {1u, 2u}) {
    const std::vector<double> a = run_state(threads, 3000), b = run_state(threads, 3000);
    ASSERT_EQ(a.size(), b.size());
    EXPECT_EQ(std::memcmp(a.data(), b.data(), a.size() * sizeof(double)), 0)
        << "threads = " << threads;
  }
  // One and two threads sum the forces in a different order: equal to round-off after a
  // short run (chaos amplifies the difference later).
  const std::vector<double> a = run_state(1, 200), b = run_state(2, 200);
  double diff = 0.0;
  for (std::size_t k = 0; k < a.size(); ++k)
    diff = std::max(diff, std::abs(a[k] - b[k]));
  EXPECT_LT(diff, 1e-9);
}

} // namespace
} // namespace enduring::dem

namespace enduring::dem {
namespace {

/// The Verlet list with its Lees–Edwards-aware rebuild criterion misses no contact: at fast
/// shear (many offset changes and boundary crossings) the active contacts always equal the
/// overlapping pairs found by brute force over all pairs with the minimum image.
TEST(Neighbours, NoContactMissedUnderFastShear) {
  Config cfg;
  cfg.shear = steady_shear(5.0);
  cfg.skin = 0.1;
  System s = fcc_lattice(4, 0.6);
  assign_random_velocities(s, 3.0, 21, 1.0);
  Simulation sim(cfg, s);
  std::size_t checked = 0;
  for (int k = 0; k < 6000; ++k) { // strain 3
    sim.step();
    if (k % 25 != 0)
      continue;
    const System& st = sim.system();
    std::size_t overlapping = 0;
    for (std::size_t i = 0; i < st.size(); ++i)
      for (std::size_t j = i + 1; j < st.size(); ++j) {
        const double rs = st.radius[i] + st.radius[j];
        if (st.box.minimum_image(st.position[j] - st.position[i]).squaredNorm() < rs * rs) {
          ++overlapping;
          const StoredContact* c = sim.contacts().find(i, j);
          ASSERT_TRUE(c != nullptr) << "pair " << i << "-" << j << " at step " << k;
        }
      }
    ASSERT_EQ(overlapping, sim.contacts().active());
    checked += overlapping;
  }
  std::printf("neighbour list: %zu contacts checked, %zu list builds, strain %.2f\n", checked,
              sim.neighbours().builds(), sim.strain());
  EXPECT_GT(checked, 10000u);
  EXPECT_GT(sim.neighbours().builds(), 20u);
}

/// A run continued from a checkpoint is bitwise identical to the uninterrupted run, for one
/// and for two threads (positions, velocities, spins, forces, the ledger, the events).
TEST(Checkpoint, ContinuesBitIdentically) {
  for (const unsigned threads : {1u, 2u}) {
    Config cfg;
    cfg.shear = steady_shear(1.0);
    cfg.threads = threads;
    Simulation a(cfg, sheared_fluid_start());
    for (int k = 0; k < 1500; ++k)
      a.step();
    const Simulation::Checkpoint c = a.checkpoint();
    Simulation b(cfg, c);
    Counter ca, cb;
    a.add_observer(ca);
    b.add_observer(cb);
    for (int k = 0; k < 1500; ++k) {
      a.step();
      b.step();
    }
    EXPECT_EQ(a.time(), b.time());
    const System &sa = a.system(), &sb = b.system();
    EXPECT_TRUE(sa.position == sb.position && sa.velocity == sb.velocity && sa.spin == sb.spin)
        << "threads = " << threads;
    const Observables oa = a.observables(), ob = b.observables();
    EXPECT_EQ(oa.ledger.work(), ob.ledger.work());
    EXPECT_EQ(oa.ledger.dissipated(), ob.ledger.dissipated());
    EXPECT_EQ(oa.elastic(), ob.elastic());
    EXPECT_EQ(oa.stress.contact, ob.stress.contact);
    EXPECT_EQ(ca.n_formed, cb.n_formed);
    EXPECT_EQ(ca.n_broken, cb.n_broken);
    EXPECT_GT(ca.n_broken, 100u);
    EXPECT_EQ(a.neighbours().builds(), b.neighbours().builds());
  }
}

/// A state taken from a sheared run keeps its Lees–Edwards offset when a new run starts from
/// it with Config::initial_strain (the contact histories start afresh).
TEST(Checkpoint, InitialStrainKeepsTheOffset) {
  Config cfg;
  cfg.shear = steady_shear(1.0);
  Simulation a(cfg, sheared_fluid_start());
  for (int k = 0; k < 3000; ++k)
    a.step();
  Config next = cfg;
  next.initial_strain = a.strain();
  const Simulation b(next, a.system());
  EXPECT_EQ(b.system().box.le_offset, a.system().box.le_offset);
  EXPECT_EQ(b.system().position, a.system().position);
  EXPECT_EQ(b.contacts().active(), a.contacts().active());
}

TEST(Config, BadInputIsReportedWithTheKey) {
  Config cfg;
  cfg.contact.exponent = 2.0;
  try {
    cfg.validate();
    FAIL() << "exponent 2 accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.key(), "Contact/Normal exponent p");
  }
  Config big_dt;
  big_dt.dt = 1e-3; // t_c/10 = 4.97e-4 for the linear defaults
  EXPECT_THROW(Simulation(big_dt, fcc_lattice(3, 0.5)), InputError);
  Config small_box;
  EXPECT_THROW(Simulation(small_box, fcc_lattice(1, 0.5)), InputError); // box < 2 x cut-off
}

} // namespace
} // namespace enduring::dem

namespace enduring::dem {
namespace {

/// Largest |a_k - b_k| over two runs' forces and torques.
double force_difference(const Simulation& a, const Simulation& b, double& scale) {
  double diff = 0.0;
  scale = 0.0;
  for (std::size_t i = 0; i < a.system().size(); ++i) {
    diff = std::max({diff, (a.force(i) - b.force(i)).norm(), (a.torque(i) - b.torque(i)).norm()});
    scale = std::max({scale, a.force(i).norm(), a.torque(i).norm()});
  }
  return diff;
}

/// The four-lane AVX2 contact kernel evaluates the same contact law as the portable one: the
/// forces, torques, springs and tallies of a sheared dense packing agree to round-off (the
/// fused multiply-adds round differently), for the linear and the Hertz law with tension
/// clipped, with spins fast enough that some twists take the std::tan branch, with sliding
/// contacts (mu = 0.3, shear rate 1) and many formations and breaks. A wrong lane, a wrong
/// transpose or a missing term would differ at O(1).
TEST(Kernel, FourLaneKernelEqualsPortableKernel) {
#if ENDURING_DEM_X86
  if (!(__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma")))
    GTEST_SKIP() << "no AVX2/FMA on this processor";
#else
  GTEST_SKIP() << "no four-lane kernel on this architecture";
#endif
  for (const bool hertz : {false, true}) {
    Config cfg;
    cfg.shear = steady_shear(1.0);
    if (hertz) {
      cfg.contact.exponent = 1.5;
      cfg.contact.forbid_tension = true;
      cfg.dt = 5e-5;
    }
    // A lattice at contact with the radii grown by up to 3% (polydisperse, overlaps ~ 0.03),
    // sheared into a dense flow.
    System start = fcc_lattice(4, 0.74);
    assign_random_velocities(start, 1.0, 3, 1.0);
    std::mt19937_64 grow(9);
    std::uniform_real_distribution<double> u01(0.0, 1.0);
    for (std::size_t i = 0; i < start.size(); ++i) {
      const double r = 1.0 + 0.03 * u01(grow);
      start.radius[i] = r;
      start.mass[i] = r * r * r;
      start.inertia[i] = 0.4 * start.mass[i] * r * r;
    }
    Simulation pre(cfg, start);
    for (int k = 0; k < 1500; ++k)
      pre.step();
    std::mt19937_64 rng(5);
    std::normal_distribution<double> g(0.0, 30.0); // twists dt |omega| / 2 ~ 1e-3
    for (std::size_t i = 0; i < pre.system().size(); ++i)
      pre.set_spin(i, Vec3(g(rng), g(rng), g(rng)));
    const Simulation::Checkpoint c = pre.checkpoint();
    const std::size_t n = pre.system().size();
    Simulation a(cfg, c), b(cfg, c);
    b.allow_simd(false);
    Counter ca, cb;
    a.add_observer(ca);
    b.add_observer(cb);
    double worst = 0.0;
    for (int k = 0; k < 200; ++k) {
      a.step();
      b.step();
      double scale = 0.0;
      const double diff = force_difference(a, b, scale);
      worst = std::max(worst, diff / scale);
    }
    std::printf("hertz %d: largest force difference / largest force %.3g over 200 steps\n",
                int(hertz), worst);
    EXPECT_LT(worst, 1e-11) << "hertz = " << hertz;
    EXPECT_GT(a.contacts().active(), 200u);
    std::size_t compared = 0;
    for (std::size_t i = 0; i < n; ++i)
      for (std::size_t j = i + 1; j < n; ++j) {
        const std::optional<ContactState> x = a.contact_state(i, j), y = b.contact_state(i, j);
        ASSERT_EQ(x.has_value(), y.has_value()) << i << "-" << j;
        if (!x)
          continue;
        ++compared;
        EXPECT_EQ(x->birth_time, y->birth_time);
        // Springs are up to ~1e-2 long here; a new contact's first increment is ~1e-7.
        EXPECT_LT((x->spring - y->spring).norm(), 1e-11 * y->spring.norm() + 1e-14);
        EXPECT_LT((x->branch - y->branch).norm(), 1e-12);
      }
    EXPECT_EQ(compared, a.contacts().active());
    const Observables oa = a.observables(), ob = b.observables();
    EXPECT_NEAR(oa.ledger.dissipated(), ob.ledger.dissipated(), 1e-10 * ob.ledger.dissipated());
    EXPECT_NEAR(oa.ledger.dissipated_sliding, ob.ledger.dissipated_sliding,
                1e-10 * ob.ledger.dissipated_sliding);
    EXPECT_GT(ob.ledger.dissipated_sliding, 0.0);
    EXPECT_EQ(ca.n_formed, cb.n_formed);
    EXPECT_EQ(ca.n_broken, cb.n_broken);
    EXPECT_GT(ca.n_broken, 10u);
  }
}

} // namespace
} // namespace enduring::dem

namespace enduring::dem {
namespace {

/// A dense polydisperse packing sheared at rate 1 (the kernel tests' start): many contacts,
/// sliding, formations and breaks.
Simulation::Checkpoint dense_sheared_checkpoint(const Config& cfg) {
  System start = fcc_lattice(4, 0.74);
  assign_random_velocities(start, 1.0, 3, 1.0);
  std::mt19937_64 grow(9);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  for (std::size_t i = 0; i < start.size(); ++i) {
    const double r = 1.0 + 0.03 * u01(grow);
    start.radius[i] = r;
    start.mass[i] = r * r * r;
    start.inertia[i] = 0.4 * start.mass[i] * r * r;
  }
  Simulation pre(cfg, start);
  for (int k = 0; k < 1500; ++k)
    pre.step();
  return pre.checkpoint();
}

/// Positions, velocities and spins, bit for bit.
bool same_state(const Simulation& a, const Simulation& b) {
  const System &x = a.system(), &y = b.system();
  const std::size_t bytes = x.size() * sizeof(Vec3);
  return std::memcmp(x.position.data(), y.position.data(), bytes) == 0 &&
         std::memcmp(x.velocity.data(), y.velocity.data(), bytes) == 0 &&
         std::memcmp(x.spin.data(), y.spin.data(), bytes) == 0;
}

/// The eight-lane AVX-512 pair scan and kernel do the four-lane code's lane arithmetic (the
/// compiler may fuse the multiply-adds of |d|^2 differently), and add the forces in the same
/// contact order: forces, torques, springs and tallies agree to round-off with the four-lane
/// path over 200 steps of a sheared dense packing (linear and Hertz with tension clipped, with
/// sliding, formations and breaks). A wrong lane or transpose would differ at O(1).
TEST(Kernel, EightLaneKernelEqualsFourLaneKernel) {
#if ENDURING_DEM_X86
  if (!(__builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq") &&
        __builtin_cpu_supports("avx512vl") && __builtin_cpu_supports("avx2") &&
        __builtin_cpu_supports("fma")))
    GTEST_SKIP() << "no AVX-512 on this processor";
#else
  GTEST_SKIP() << "no eight-lane kernel on this architecture";
#endif
  for (const bool hertz : {false, true}) {
    Config cfg;
    cfg.shear = steady_shear(1.0);
    if (hertz) {
      cfg.contact.exponent = 1.5;
      cfg.contact.forbid_tension = true;
      cfg.dt = 5e-5;
    }
    const Simulation::Checkpoint c = dense_sheared_checkpoint(cfg);
    Simulation a(cfg, c), b(cfg, c);
    b.allow_avx512(false);
    double worst = 0.0;
    for (int k = 0; k < 200; ++k) {
      a.step();
      b.step();
      double scale = 0.0;
      const double diff = force_difference(a, b, scale);
      worst = std::max(worst, diff / scale);
    }
    std::printf("hertz %d: eight vs four lanes, largest force difference / largest force %.3g\n",
                int(hertz), worst);
    EXPECT_LT(worst, 1e-11) << "hertz = " << hertz;
    EXPECT_GT(a.contacts().active(), 200u);
    const std::size_t n = a.system().size();
    std::size_t compared = 0;
    for (std::size_t i = 0; i < n; ++i)
      for (std::size_t j = i + 1; j < n; ++j) {
        const std::optional<ContactState> x = a.contact_state(i, j), y = b.contact_state(i, j);
        ASSERT_EQ(x.has_value(), y.has_value()) << i << "-" << j;
        if (!x)
          continue;
        ++compared;
        EXPECT_EQ(x->birth_time, y->birth_time);
        EXPECT_LT((x->spring - y->spring).norm(), 1e-11 * y->spring.norm() + 1e-14);
      }
    EXPECT_EQ(compared, a.contacts().active());
    const Observables oa = a.observables(), ob = b.observables();
    EXPECT_GT(ob.ledger.dissipated_sliding, 0.0);
    EXPECT_NEAR(oa.ledger.dissipated(), ob.ledger.dissipated(), 1e-10 * ob.ledger.dissipated());
    EXPECT_NEAR(oa.ledger.work_shear(), ob.ledger.work_shear(),
                1e-10 * std::abs(ob.ledger.work_shear()));
  }
}

/// The second half kick deferred into the next step's particle pass (design note in
/// simulation.hpp) is bitwise the separate kick: a run that synchronises after every step (by
/// reading the system, its forces and observables) and one that never does reach the same
/// state and the same energy ledger, on one and on two threads; a checkpoint taken from the
/// deferred state continues bit-identically. Negative control: a run with one step fewer
/// differs.
TEST(Determinism, DeferredKickEqualsSeparateKick) {
  for (const unsigned threads : {1u, 2u}) {
    Config cfg;
    cfg.shear = steady_shear(1.0);
    cfg.threads = threads;
    const Simulation::Checkpoint c = dense_sheared_checkpoint(cfg);
    Simulation deferred(cfg, c), synced(cfg, c), shorter(cfg, c);
    double force_sum = 0.0;
    for (int k = 0; k < 400; ++k) {
      deferred.step();
      synced.step();
      force_sum += synced.force(k % synced.system().size()).norm();
      if (k < 399)
        shorter.step();
    }
    EXPECT_GT(force_sum, 0.0);
    EXPECT_TRUE(same_state(deferred, synced)) << "threads = " << threads;
    EXPECT_FALSE(same_state(shorter, synced)) << "threads = " << threads;
    const EnergyLedger ld = deferred.observables().ledger, ls = synced.observables().ledger;
    EXPECT_EQ(std::memcmp(&ld, &ls, sizeof(EnergyLedger)), 0) << "threads = " << threads;
    // Both are synchronised now; 100 more steps from a checkpoint of one equal 100 more of the
    // other.
    Simulation resumed(cfg, deferred.checkpoint());
    for (int k = 0; k < 100; ++k) {
      resumed.step();
      synced.step();
    }
    EXPECT_TRUE(same_state(resumed, synced)) << "threads = " << threads;
  }
}

// kick_drift's AVX2 particle pass does the scalar pass's operations in the same order (no
// FMA), so a run is bitwise the same with either, on one thread and on two (the per-thread
// force buffers summed in the pass).
TEST(Kernel, VectorParticlePassEqualsScalarPass) {
#if ENDURING_DEM_X86
  if (!__builtin_cpu_supports("avx2"))
    GTEST_SKIP() << "no AVX2 on this processor";
#else
  GTEST_SKIP() << "no vector particle pass on this architecture";
#endif
  for (const unsigned threads : {1u, 2u}) {
    Config cfg;
    cfg.shear = steady_shear(1.0);
    cfg.threads = threads;
    const Simulation::Checkpoint c = dense_sheared_checkpoint(cfg);
    Simulation vector(cfg, c), scalar(cfg, c), shorter(cfg, c);
    scalar.allow_simd_particle_pass(false);
    shorter.allow_simd_particle_pass(false);
    for (int k = 0; k < 400; ++k) {
      vector.step();
      scalar.step();
      if (k < 399)
        shorter.step();
    }
    EXPECT_TRUE(same_state(vector, scalar)) << "threads = " << threads;
    EXPECT_FALSE(same_state(shorter, scalar)) << "threads = " << threads;
    const EnergyLedger lv = vector.observables().ledger, ls = scalar.observables().ledger;
    EXPECT_EQ(std::memcmp(&lv, &ls, sizeof(EnergyLedger)), 0) << "threads = " << threads;
  }
}

} // namespace
} // namespace enduring::dem
