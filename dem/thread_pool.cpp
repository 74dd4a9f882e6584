#include "dem/thread_pool.hpp"

#include <chrono>
#include <cstdlib>
#include <cstring>
#include <sched.h>
#include <utility>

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

void bind_to(int cpu) {
  cpu_set_t one;
  CPU_ZERO(&one);
  CPU_SET(cpu, &one);
  sched_setaffinity(0, sizeof one, &one); // the calling thread; a failure leaves it unbound
}

} // namespace

ThreadPool::ThreadPool(unsigned threads) {
  const char* env = std::getenv("ENDURING_THREAD_BIND");
  const bool allowed = !(env && std::strcmp(env, "0") == 0);
  // The processors to choose from: the caller's affinity when the first pool of the process
  // was made (a later pool's caller may already be bound by an earlier pool that is alive).
  static const std::pair<bool, cpu_set_t> process_mask = [] {
    cpu_set_t m;
    CPU_ZERO(&m);
    const bool ok = sched_getaffinity(0, sizeof m, &m) == 0;
    return std::make_pair(ok, m);
  }();
  if (threads > 1 && allowed && process_mask.first &&
      sched_getaffinity(0, sizeof caller_mask_, &caller_mask_) == 0 &&
      CPU_COUNT(&process_mask.second) >= int(threads)) {
    for (int c = 0; c < CPU_SETSIZE && cpus_.size() < threads; ++c)
      if (CPU_ISSET(c, &process_mask.second))
        cpus_.push_back(c);
    bind_to(cpus_[0]);
  }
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
  if (bound())
    sched_setaffinity(0, sizeof caller_mask_, &caller_mask_);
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
  if (bound())
    bind_to(cpus_[index]);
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
