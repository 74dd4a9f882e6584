#include "dem/thread_pool.hpp"

namespace enduring::dem {

namespace {
constexpr int spin_limit = 20000; // about 10-50 us before blocking
}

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
  start_.notify_all();
  task(0);
  for (int k = 0; k < spin_limit; ++k)
    if (pending_.load(std::memory_order_acquire) == 0)
      return;
  std::unique_lock<std::mutex> lock(mutex_);
  done_.wait(lock, [this] { return pending_.load(std::memory_order_acquire) == 0; });
}

void ThreadPool::work(unsigned index) {
  std::size_t seen = 0;
  for (;;) {
    bool ready = false;
    for (int k = 0; k < spin_limit && !ready; ++k)
      ready = generation_.load(std::memory_order_acquire) != seen;
    const std::function<void(unsigned)>* task = nullptr;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      if (!ready)
        start_.wait(lock, [&] { return generation_.load(std::memory_order_acquire) != seen; });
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
