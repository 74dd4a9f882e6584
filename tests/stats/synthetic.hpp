// Synthetic contact streams: Poisson formation at rate lambda, life spans from a known law,
// directions from a known distribution, and a deterministic force model, fed to AgeStatistics
// exactly as the engine would (events in time order, a sample of all current contacts every
// interval, the closing sample at the window's end).
#pragma once

#include "dem/stats/age_statistics.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <random>
#include <set>
#include <vector>

namespace enduring::dem::stats::test {

using Rng = std::mt19937_64;

struct Contact {
  std::size_t id;
  double birth, death;
  Vec3 n, tangential;
  double fn_dashpot;
};

/// An isotropic unit vector.
inline Vec3 isotropic(Rng& rng) {
  std::normal_distribution<double> g;
  Vec3 v(g(rng), g(rng), g(rng));
  return v / v.norm();
}

/// Unit vectors with density (1/4 pi)(1 + beta (3 (n.e)^2 - 1)), by rejection (|beta| <= 1/2
/// or beta <= 1 keeps it positive).
inline std::function<Vec3(Rng&)> anisotropic(const Vec3& e, double beta) {
  return [e, beta](Rng& rng) {
    std::uniform_real_distribution<double> u(0.0, 1.0);
    const double fmax = 1.0 + 2.0 * std::max(beta, 0.0);
    while (true) {
      const Vec3 n = isotropic(rng);
      const double c = n.dot(e);
      if (u(rng) * fmax < 1.0 + beta * (3.0 * c * c - 1.0))
        return n;
    }
  };
}

/// A stream of contacts born in [begin, end] at rate lambda, with life spans from `life`.
struct Stream {
  std::vector<Contact> contacts;
  Stream(double lambda, double begin, double end, const std::function<double(Rng&)>& life,
         const std::function<Vec3(Rng&)>& direction, std::uint64_t seed, std::size_t first_id = 0) {
    Rng rng(seed);
    std::exponential_distribution<double> gap(lambda);
    std::normal_distribution<double> g;
    for (double t = begin + gap(rng); t < end; t += gap(rng)) {
      Contact c;
      c.id = first_id + contacts.size();
      c.birth = t;
      c.death = t + life(rng);
      c.n = direction(rng);
      const Vec3 r(g(rng), g(rng), g(rng));
      c.tangential = 5.0 * (r - r.dot(c.n) * c.n);
      c.fn_dashpot = 10.0 * g(rng);
      contacts.push_back(c);
    }
  }
};

/// The sample of a contact at time t: the normal spring force grows with age, as for a loaded
/// enduring contact; overlap 0.01.
inline ContactSample sample_of(const Contact& c, double t) {
  ContactSample s;
  s.i = 2 * c.id;
  s.j = 2 * c.id + 1;
  s.birth_time = c.birth;
  s.normal = c.n;
  s.overlap = 0.01;
  s.branch = (2.0 - s.overlap) * c.n;
  s.fn_spring = 100.0 * (1.0 + std::min(t - c.birth, 5.0));
  s.fn_dashpot = c.fn_dashpot;
  s.fn_total = s.fn_spring + s.fn_dashpot;
  s.tangential = c.tangential;
  s.force = -s.fn_total * c.n + c.tangential;
  return s;
}

/// What the feeder saw: the directly summed contact stress of all samples (sum f (x) branch).
struct Fed {
  Mat3 moment_sum = Mat3::Zero();
  std::size_t samples = 0, sampled = 0;
};

/// Feeds the streams to the accumulator over its window with samples every interval; breaks
/// are delivered with their last state. Finishes the accumulator.
inline Fed feed(AgeStatistics& acc, const std::vector<const Stream*>& streams) {
  struct Event {
    double time;
    bool formed;
    const Contact* c;
  };
  const AgeStatisticsSettings& s = acc.settings();
  std::vector<Event> events;
  for (const Stream* st : streams)
    for (const Contact& c : st->contacts) {
      events.push_back({c.birth, true, &c});
      if (c.death <= s.window_end)
        events.push_back({c.death, false, &c});
    }
  std::sort(events.begin(), events.end(),
            [](const Event& a, const Event& b) { return a.time < b.time; });
  const auto n = std::size_t(std::llround((s.window_end - s.window_start) / s.interval));
  std::set<std::pair<std::size_t, const Contact*>> alive;
  Fed fed;
  std::size_t e = 0;
  for (std::size_t k = 0; k <= n; ++k) {
    const double t = s.window_start + (s.window_end - s.window_start) * double(k) / double(n);
    for (; e < events.size() && events[e].time <= t; ++e) {
      const Contact& c = *events[e].c;
      if (events[e].formed) {
        alive.insert({c.id, &c});
        acc.formed(2 * c.id, 2 * c.id + 1, c.birth, c.birth);
      } else {
        alive.erase({c.id, &c});
        acc.broken_with_state(sample_of(c, c.death), c.death);
      }
    }
    acc.begin_sample(t);
    ++fed.samples;
    for (const auto& [id, c] : alive) {
      const ContactSample cs = sample_of(*c, t);
      fed.moment_sum += cs.force * cs.branch.transpose();
      ++fed.sampled;
      acc.sample(cs);
    }
  }
  acc.finish();
  return fed;
}

/// Settings for a steady synthetic window.
inline AgeStatisticsSettings window(double start, double end, double interval, int blocks) {
  AgeStatisticsSettings s;
  s.window_start = start;
  s.window_end = end;
  s.interval = interval;
  s.blocks = blocks;
  return s;
}

inline const Dataset& find(const std::vector<Dataset>& ds, const std::string& name) {
  for (const Dataset& d : ds)
    if (d.name == name)
      return d;
  throw std::runtime_error("no dataset " + name);
}

} // namespace enduring::dem::stats::test
