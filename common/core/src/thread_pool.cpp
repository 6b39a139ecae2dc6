#include "safescad/thread_pool.hpp"

#include <algorithm>
#include <climits>
#include <utility>

namespace safescad {

ThreadPool::ThreadPool(int threads) : threads_(std::max(1, threads)) {
  for (int t = 1; t < threads_; ++t) workers_.emplace_back([this, t] { loop(t); });
}

ThreadPool::~ThreadPool() {
  {
    std::lock_guard<std::mutex> g(m_);
    stop_ = true;
    ++epoch_;
  }
  cv_.notify_all();
  for (auto& w : workers_) w.join();
}

void ThreadPool::run(int n, const std::function<void(int, int)>& fn, int chunk) {
  if (n <= 0) return;
  chunk = std::max(1, chunk);
  if (threads_ == 1) {
    for (int i = 0; i < n; ++i) fn(0, i);
    return;
  }
  {
    std::lock_guard<std::mutex> g(m_);
    fn_ = &fn;
    n_ = n;
    chunk_ = chunk;
    next_.store(0);
    error_ = nullptr;
    busy_ = threads_ - 1;
    ++epoch_;
  }
  cv_.notify_all();
  work(0);
  std::exception_ptr error;
  {
    std::unique_lock<std::mutex> lk(m_);
    done_.wait(lk, [&] { return busy_ == 0; });
    fn_ = nullptr;
    error = std::exchange(error_, nullptr);
  }
  if (error) std::rethrow_exception(error);
}

void ThreadPool::work(int thread) noexcept {
  try {
    for (;;) {
      const int b = next_.fetch_add(chunk_);
      if (b >= n_) break;
      const int e = b > n_ - chunk_ ? n_ : b + chunk_;
      for (int i = b; i < e; ++i) (*fn_)(thread, i);
    }
  } catch (...) {
    // Stop handing out chunks (a value no fetch_add from here can bring back below n_).
    next_.store(INT_MAX / 2);
    std::lock_guard<std::mutex> g(m_);
    if (!error_) error_ = std::current_exception();
  }
}

void ThreadPool::loop(int thread) {
  uint64_t seen = 0;
  for (;;) {
    {
      std::unique_lock<std::mutex> lk(m_);
      cv_.wait(lk, [&] { return epoch_ != seen; });
      seen = epoch_;
      if (stop_) return;
    }
    work(thread);
    {
      std::lock_guard<std::mutex> g(m_);
      if (--busy_ == 0) done_.notify_one();
    }
  }
}

}  // namespace safescad
