#include "core/worker_pool.h"

#include <stdexcept>

namespace casrl {

WorkerPool::WorkerPool(int threads) {
  if (threads < 1) throw std::invalid_argument("WorkerPool: threads must be >= 1");
  errors_.resize(static_cast<std::size_t>(threads));
  try {
    for (int i = 1; i < threads; ++i) workers_.emplace_back([this, i] { work(i); });
  } catch (...) {
    {
      std::lock_guard<std::mutex> lk(mu_);
      stop_ = true;
    }
    start_cv_.notify_all();
    for (auto& t : workers_) t.join();
    throw;
  }
}

WorkerPool::~WorkerPool() {
  {
    std::lock_guard<std::mutex> lk(mu_);
    stop_ = true;
  }
  start_cv_.notify_all();
  for (auto& t : workers_) t.join();
}

void WorkerPool::work(int id) {
  std::size_t seen = 0;
  for (;;) {
    const std::function<void(int)>* task = nullptr;
    {
      std::unique_lock<std::mutex> lk(mu_);
      start_cv_.wait(lk, [&] { return stop_ || generation_ != seen; });
      if (stop_) return;
      seen = generation_;
      if (id >= parts_) continue;
      task = task_;
    }
    std::exception_ptr err;
    try {
      (*task)(id);
    } catch (...) {
      err = std::current_exception();
    }
    {
      // Moved, not copied: the worker must keep no reference to the exception once the caller may have it, or the
      // worker's release could be the last one and free the exception after the caller read it, ordered only by
      // libstdc++'s (uninstrumented) reference count — a ThreadSanitizer report.
      std::lock_guard<std::mutex> lk(mu_);
      errors_[static_cast<std::size_t>(id)] = std::move(err);
      if (--pending_ == 0) done_cv_.notify_all();
    }
  }
}

void WorkerPool::run(int parts, const std::function<void(int)>& task) {
  if (parts < 1) return;
  if (parts > threads()) throw std::invalid_argument("WorkerPool::run: more parts than threads");
  {
    std::lock_guard<std::mutex> lk(mu_);
    task_ = &task;
    parts_ = parts;
    pending_ = parts - 1;
    for (auto& e : errors_) e = nullptr;
    ++generation_;
  }
  if (parts > 1) start_cv_.notify_all();
  try {
    task(0);
  } catch (...) {
    errors_[0] = std::current_exception();
  }
  std::unique_lock<std::mutex> lk(mu_);
  done_cv_.wait(lk, [&] { return pending_ == 0; });
  task_ = nullptr;
  for (const auto& e : errors_) {
    if (e) std::rethrow_exception(e);
  }
}

}  // namespace casrl
