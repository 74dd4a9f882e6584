// A fixed set of worker threads that run one function on every thread index and wait for all
// of them (the caller is thread 0). Work is split by index, so results do not depend on timing.
// Waiting polls briefly, then polls with sched_yield() for up to half a millisecond (a DEM step
// dispatches two short tasks), then blocks (thread_pool.cpp).
//
// Binding: when the process may run on at least as many processors as the pool has threads,
// thread t is bound to the t-th of them for the pool's lifetime (the caller's own binding is
// restored when the pool is destroyed), as Open MPI binds ranks to cores. Unbound, Linux was
// seen to keep both threads of a two-thread run on one processor for the whole run (the
// threads alternate in their waits, so each is always "cache hot" and the load balancer does
// not move it): a speed-up of 0.95 instead of 1.9. ENDURING_THREAD_BIND=0 leaves the threads
// unbound.
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstddef>
#include <functional>
#include <mutex>
#include <sched.h>
#include <thread>
#include <vector>

namespace enduring::dem {

class ThreadPool {
public:
  explicit ThreadPool(unsigned threads);
  ~ThreadPool();
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;

  /// Runs task(t) for t = 0 .. threads-1 concurrently and returns when all have finished.
  void run(const std::function<void(unsigned)>& task);

  /// Whether the threads are bound to processors (see above).
  bool bound() const { return !cpus_.empty(); }

  /// The range [begin, end) of thread t when n items are split evenly.
  static std::size_t begin(std::size_t n, unsigned t, unsigned threads) { return n * t / threads; }

private:
  void work(unsigned index);

  std::vector<std::thread> workers_;
  std::mutex mutex_;
  std::condition_variable start_, done_;
  const std::function<void(unsigned)>* task_ = nullptr;
  std::atomic<std::size_t> generation_{0};
  std::atomic<unsigned> pending_{0};
  std::atomic<unsigned> sleepers_{0}; ///< workers blocked on start_ (run() notifies only then)
  bool stop_ = false;
  std::vector<int> cpus_;   ///< thread t's processor; empty when unbound
  cpu_set_t caller_mask_{}; ///< the caller's affinity before the pool bound it
};

} // namespace enduring::dem
