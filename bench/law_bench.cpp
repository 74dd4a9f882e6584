// One update of the age-spectrum law (coupling/law.hpp) at one material point: the FEM calls
// it at every quadrature point and Newton iteration, so it must stay far below the assembly
// cost (target: under 5 us with 64 cohorts on one core; docs/performance.md).
#include "coupling/law.hpp"

#include <benchmark/benchmark.h>

using namespace enduring;
using namespace enduring::law;

namespace {

/// The example law with an anisotropic fabric in every bin, the tension clamp on and the slow
/// rates of Eqs. 24-25 switched on; optionally contact dashpots in every cohort (3.3a, the
/// calibrated laws' default).
Parameters bench_law(bool formation, double viscosity = 0.0) {
  Parameters p = Parameters::example();
  p.stiffness = StiffnessModel::fabric;
  p.tangential_ratio = 0.4;
  // The fabric of a few weighted contact directions, more along the compression axis x - z.
  const Vec3 directions[] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {1, 0, -1}, {1, 0, 1}, {1, 1, -1}};
  const double weights[] = {1.0, 1.0, 1.0, 2.0, 0.5, 0.4};
  Fabric f;
  f.nn.setZero();
  f.nnnn.fill(0.0);
  for (int i = 0; i < 6; ++i) {
    const Vec3 n = directions[i].normalized();
    const double w = weights[i] / 5.9;
    f.nn += w * Mat3(n * n.transpose());
    for (int m = 0; m < 15; ++m) {
      double v = w;
      for (int q = 0; q < 4; ++q)
        v *= n(Fabric::nnnn_order[m][q] - 'x');
      f.nnnn[m] += v;
    }
  }
  p.fabric.assign(p.bins(), f);
  p.c_p = 0.3;
  p.c_f = 0.1;
  if (!formation)
    p.formation_coefficient = 0.0;
  p.viscosity = viscosity;
  return p;
}

/// `cohorts` long-age cohorts at distinct ages carrying a compressive stress.
State loaded_state(const Law& law, int cohorts) {
  State s = law.initial_state();
  for (int i = 0; i < cohorts; ++i)
    law.add_cohort(s, 0.1, 1.0 + 0.5 * i, -0.1 * Mat3::Identity());
  return s;
}

Mat3 shear(double rate) {
  Mat3 L = Mat3::Zero();
  L(0, 2) = rate;
  return L;
}

// Perturbed, no formation: long-age cohorts keep their ages, so the count stays fixed. Second
// argument 1: with contact dashpots in every cohort (docs/theory.md 3.3a; `enduring fit`'s
// default), one more 6x6 map and spatial rotation per cohort.
void BM_LawStep(benchmark::State& bench) {
  const Law law(bench_law(false, bench.range(1) ? 0.5 : 0.0));
  State s = loaded_state(law, static_cast<int>(bench.range(0)));
  const Mat3 L = shear(1e-3);
  for (auto _ : bench) {
    law.step(s, L, 1e-3, true);
    benchmark::DoNotOptimize(s.cohorts.data());
  }
  bench.counters["cohorts"] = static_cast<double>(s.cohorts.size());
}
BENCHMARK(BM_LawStep)->Args({16, 0})->Args({64, 0})->Args({64, 1});

// Steady shear from a developed spectrum (20000 steps of 1e-3 at 0.1): formation, merging, the
// clamp.
void steady_shear_steps(benchmark::State& bench, const Parameters& p) {
  const Law law(p);
  State s = law.initial_state();
  for (int i = 0; i < 20000; ++i)
    law.step(s, shear(0.1), 1e-3, false);
  for (auto _ : bench) {
    law.step(s, shear(0.1), 1e-3, false);
    benchmark::DoNotOptimize(s.cohorts.data());
  }
  bench.counters["cohorts"] = static_cast<double>(s.cohorts.size());
}

void BM_LawStepSteadyShear(benchmark::State& bench) {
  steady_shear_steps(bench, bench_law(true));
}
BENCHMARK(BM_LawStepSteadyShear);

// The same with the cuts at bin edges (law.prm Cut at bin edges, docs/theory.md 3.7).
void BM_LawStepSteadyShearCuts(benchmark::State& bench) {
  Parameters p = bench_law(true);
  p.cut_at_edges = true;
  steady_shear_steps(bench, p);
}
BENCHMARK(BM_LawStepSteadyShearCuts);

// The same with a strain-age stiffness and the unloading per strain (docs/theory.md 3.3c-d,
// `enduring fit --stiffness-age strain --unloading-age strain`).
void BM_LawStepSteadyShearStrainUnloading(benchmark::State& bench) {
  Parameters p = bench_law(true);
  p.stiffness_strain_rate = 0.1;
  p.unloading_per_strain.assign(p.bins(), 20.0);
  steady_shear_steps(bench, p);
}
BENCHMARK(BM_LawStepSteadyShearStrainUnloading);

// The step with the consistent tangent (what a Newton iteration asks for); second argument as
// above.
void BM_LawStepWithTangent(benchmark::State& bench) {
  const Law law(bench_law(false, bench.range(1) ? 0.5 : 0.0));
  State s = loaded_state(law, static_cast<int>(bench.range(0)));
  Mat6 tangent;
  for (auto _ : bench) {
    law.step(s, shear(1e-3), 1e-3, true, &tangent);
    benchmark::DoNotOptimize(tangent.data());
  }
}
BENCHMARK(BM_LawStepWithTangent)->Args({64, 0})->Args({64, 1});

} // namespace
