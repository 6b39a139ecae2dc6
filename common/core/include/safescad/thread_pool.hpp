// The project's one thread pool (conventions 17): persistent workers that share out the
// indices of each run() in dynamic chunks, so a caller that runs many small batches (the
// synthesiser, once per generation) does not respawn threads every time; the first
// exception any worker throws is rethrown to the caller once every worker has stopped.
#pragma once
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <exception>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace safescad {

class ThreadPool {
 public:
  /// `threads` workers in all, the calling thread included (values below 1 are taken as 1;
  /// with 1, run() calls fn inline and starts no thread).
  explicit ThreadPool(int threads);
  ~ThreadPool();
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;

  int threads() const noexcept { return threads_; }

  /// Calls fn(thread, i) for every i in [0, n) exactly once, thread in [0, threads()) the
  /// worker running it (0 is the calling thread), handing out `chunk` consecutive indices at
  /// a time. Returns when all workers are done. When fn throws, no further chunks are
  /// started, the ones already running finish, and the first exception is rethrown here;
  /// the pool stays usable. Not reentrant: one run() at a time, not from inside fn.
  void run(int n, const std::function<void(int thread, int i)>& fn, int chunk = 1);

 private:
  void work(int thread) noexcept;
  void loop(int thread);

  int threads_;
  std::vector<std::thread> workers_;
  std::mutex m_;
  std::condition_variable cv_, done_;
  const std::function<void(int, int)>* fn_ = nullptr;
  int n_ = 0, chunk_ = 1, busy_ = 0;
  uint64_t epoch_ = 0;
  bool stop_ = false;
  std::atomic<int> next_{0};
  std::exception_ptr error_;  // the first exception of this run (guarded by m_)
};

}  // namespace safescad
