// dem/thread_pool: the binding of threads to processors (dem/thread_pool.hpp).
#include "dem/thread_pool.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <sched.h>
#include <set>
#include <vector>

namespace enduring::dem {
namespace {

cpu_set_t current_mask() {
  cpu_set_t m;
  CPU_ZERO(&m);
  EXPECT_EQ(sched_getaffinity(0, sizeof m, &m), 0);
  return m;
}

/// The processor each thread of the pool runs a task on.
std::vector<int> cpus_of(ThreadPool& pool, unsigned threads) {
  std::vector<std::atomic<int>> seen(threads);
  pool.run([&](unsigned t) { seen[t] = sched_getcpu(); });
  std::vector<int> out;
  for (const auto& s : seen)
    out.push_back(s.load());
  return out;
}

TEST(ThreadPool, BindsEachThreadToItsOwnProcessorAndRestoresTheCaller) {
  const cpu_set_t before = current_mask();
  if (CPU_COUNT(&before) < 2)
    GTEST_SKIP() << "this process may run on one processor only";
  {
    ThreadPool pool(2);
    ASSERT_TRUE(pool.bound());
    for (int round = 0; round < 20; ++round) {
      const std::vector<int> cpus = cpus_of(pool, 2);
      EXPECT_NE(cpus[0], cpus[1]) << "round " << round;
    }
    const cpu_set_t inside = current_mask();
    EXPECT_EQ(CPU_COUNT(&inside), 1); // the caller is thread 0
    // A second pool made while the first binds the caller still chooses from the process's
    // processors (not from the caller's one), and binds too.
    {
      ThreadPool nested(2);
      EXPECT_TRUE(nested.bound());
      const std::vector<int> cpus = cpus_of(nested, 2);
      EXPECT_NE(cpus[0], cpus[1]);
    }
  }
  const cpu_set_t after = current_mask();
  EXPECT_TRUE(CPU_EQUAL(&before, &after)) << "the caller's affinity is restored";
}

TEST(ThreadPool, EnvironmentLeavesTheThreadsUnbound) {
  const cpu_set_t before = current_mask();
  setenv("ENDURING_THREAD_BIND", "0", 1);
  {
    ThreadPool pool(2);
    EXPECT_FALSE(pool.bound());
    const cpu_set_t inside = current_mask();
    EXPECT_TRUE(CPU_EQUAL(&before, &inside));
  }
  unsetenv("ENDURING_THREAD_BIND");
  ThreadPool one(1); // a single thread is never bound
  EXPECT_FALSE(one.bound());
}

} // namespace
} // namespace enduring::dem
