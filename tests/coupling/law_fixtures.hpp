// Shared set-ups for the coupling tests.
#pragma once

#include "coupling/law.hpp"

#include <cmath>
#include <vector>

namespace enduring::law::testing {

/// One bin [0, inf) with constant population and stress rates, isotropic stiffness 2 G I_sym per
/// contact, no formation, tension clamp off: the single-cohort closed forms.
inline Parameters single_bin(double population_rate, double stress_rate, double G = 1.0) {
  Parameters p;
  p.partition = AgePartition(std::vector<double>{});
  p.long_bins = 0;
  p.population_rate = {population_rate};
  p.stress_rate = {stress_rate};
  p.stiffness_scale = {G};
  p.fabric = {Fabric{}};
  p.tension_clamp = false;
  return p;
}

/// The fabric of a weighted set of contact directions (normalized).
inline Fabric fabric_of(const std::vector<Vec3>& directions, const std::vector<double>& weights) {
  Fabric f;
  f.nn.setZero();
  f.nnnn.fill(0.0);
  double total = 0.0;
  for (double w : weights)
    total += w;
  for (std::size_t i = 0; i < directions.size(); ++i) {
    const Vec3 n = directions[i].normalized();
    const double w = weights[i] / total;
    f.nn += w * Mat3(n * n.transpose()); // exactly symmetric
    for (int m = 0; m < 15; ++m) {
      double v = w;
      for (int q = 0; q < 4; ++q)
        v *= n(Fabric::nnnn_order[m][q] - 'x');
      f.nnnn[m] += v;
    }
  }
  return f;
}

/// A sheared-looking anisotropic fabric: more contacts along the compression axis
/// (x - z)/sqrt2 and in the flow direction, weight w_layer on the layer directions.
inline Fabric sheared_fabric(double w_layer) {
  std::vector<Vec3> d;
  std::vector<double> w;
  for (int i = 0; i < 3; ++i) {
    Vec3 e = Vec3::Zero();
    e(i) = 1.0;
    d.push_back(e);
    w.push_back(1.0);
  }
  d.push_back(Vec3(1, 0, -1));
  w.push_back(2.0);
  d.push_back(Vec3(1, 0, 1));
  w.push_back(0.5);
  d.push_back(Vec3(1, 0, -0.3));
  w.push_back(w_layer);
  d.push_back(Vec3(0, 1, 1));
  w.push_back(0.7);
  d.push_back(Vec3(1, 1, -1));
  w.push_back(0.4);
  return fabric_of(d, w);
}

/// A full law: standard partition, short-age table, Eq. 23 long ages, slow rates, formation with
/// onset stress, anisotropic fabric per bin, tension clamp on.
inline Parameters full_law(ObjectiveRate rate = ObjectiveRate::jaumann) {
  Parameters p = Parameters::example();
  p.stiffness = StiffnessModel::fabric;
  p.tangential_ratio = 0.4;
  for (std::size_t k = 0; k < p.bins(); ++k) {
    p.fabric[k] = sheared_fabric(0.2 + 0.1 * static_cast<double>(k));
    p.stiffness_scale[k] = 1.0 + 0.3 * static_cast<double>(k);
  }
  p.shear_rate_min = 1e-3;
  p.c_p = 0.3;
  p.c_f = 0.1;
  p.objective_rate = rate;
  return p;
}

inline Mat3 shear(double rate) {
  Mat3 L = Mat3::Zero();
  L(0, 2) = rate; // v_x = rate z
  return L;
}

inline double relative(const Mat3& a, const Mat3& b) {
  return (a - b).norm() / std::max(b.norm(), 1e-300);
}

} // namespace enduring::law::testing
