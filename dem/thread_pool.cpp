#include "dem/thread_pool.hpp"

#include <chrono>
#include <sched.h>

namespace enduring::dem {

namespace {

/// How a waiting thread waits: a short busy poll (with the pause hint, so that a sibling
/// hardware thread keeps its issue slots), then polling with sched_yield() (an idle processor
/// returns at once, so the wait still ends within microseconds; a processor that another
/// runnable process wants is handed over) up to yield_time, then blocking. A DEM step dispatches
/// two tasks, some 50-300 us each, and the two threads finish a task some microseconds to tens
/// of microseconds apart: a blocked thread costs a futex wake-up and, on a virtual machine, the
/// wake-up of an idle virtual processor (tens of microseconds), every dispatch.
constexpr int pause_polls = 2000;
constexpr auto yield_time = std::chrono::microseconds(500);

inline void pause() {
#if defined(__x86_64__) || defined(__i386__)
  __builtin_ia32_pause();
#endif
}

/// Waits until ready() or the time is up; returns ready().
template <class Ready> bool spin_until(Ready ready) {
  for (int k = 0; k < pause_polls; ++k) {
    if (ready())
      return true;
    pause();
  }
  const auto end = std::chrono::steady_clock::now() + yield_time;
  for (;;) {
    for (int k = 0; k < 16; ++k) {
      if (ready())
        return true;
      sched_yield();
    }
    if (std::chrono::steady_clock::now() > end)
      return ready();
  }
}

} // namespace

ThreadPool::ThreadPool(unsigned threads) {
  for (unsigned t = 1; t < threads; ++t)
    workers_.emplace_back([this, t] { work(t); });
}

ThreadPool::~ThreadPool() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
    generation_.fetch_add(1, std::memory_order_release);
  }
  start_.notify_all();
  for (std::thread& w : workers_)
    w.join();
}

void ThreadPool::run(const std::function<void(unsigned)>& task) {
  if (workers_.empty()) {
    task(0);
    return;
  }
  {
    std::lock_guard<std::mutex> lock(mutex_);
    task_ = &task;
    pending_.store(unsigned(workers_.size()), std::memory_order_relaxed);
    generation_.fetch_add(1, std::memory_order_release);
  }
  if (sleepers_.load(std::memory_order_acquire) > 0)
    start_.notify_all();
  task(0);
  if (spin_until([this] { return pending_.load(std::memory_order_acquire) == 0; }))
    return;
  std::unique_lock<std::mutex> lock(mutex_);
  done_.wait(lock, [this] { return pending_.load(std::memory_order_acquire) == 0; });
}

void ThreadPool::work(unsigned index) {
  std::size_t seen = 0;
  for (;;) {
    const bool ready =
        spin_until([&] { return generation_.load(std::memory_order_acquire) != seen; });
    const std::function<void(unsigned)>* task = nullptr;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      if (!ready) {
        sleepers_.fetch_add(1, std::memory_order_acq_rel);
        start_.wait(lock, [&] { return generation_.load(std::memory_order_acquire) != seen; });
        sleepers_.fetch_sub(1, std::memory_order_acq_rel);
      }
      if (stop_)
        return;
      seen = generation_.load(std::memory_order_acquire);
      task = task_;
    }
    (*task)(index);
    if (pending_.fetch_sub(1, std::memory_order_acq_rel) == 1) {
      std::lock_guard<std::mutex> lock(mutex_);
      done_.notify_one();
    }
  }
}

} // namespace enduring::dem
