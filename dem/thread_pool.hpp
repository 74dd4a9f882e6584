// A fixed set of worker threads that run one function on every thread index and wait for all
// of them (the caller is thread 0). Work is split by index, so results do not depend on timing.
// Waiting polls briefly, then polls with sched_yield() for up to half a millisecond (a DEM step
// dispatches two short tasks), then blocks (thread_pool.cpp).
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstddef>
#include <functional>
#include <mutex>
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
};

} // namespace enduring::dem
