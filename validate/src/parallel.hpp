// Runs fn(i, w) for i = 0 .. count-1 on `threads` threads (the calling one included, w =
// 0 .. threads-1 the worker running it), each index exactly once; the first exception stops
// the others from taking new indices and is rethrown. Internal to the validate library.
#pragma once
#include <algorithm>
#include <atomic>
#include <exception>
#include <thread>
#include <vector>

namespace safescad::validation::detail {

template <typename Fn>
void parallel_for(int count, int threads, Fn&& fn) {
  threads = std::max(1, std::min(threads, count));
  std::atomic<int> next{0};
  std::vector<std::exception_ptr> errors(static_cast<size_t>(threads));
  auto work = [&](int w) {
    try {
      for (int i; (i = next.fetch_add(1)) < count;) fn(i, w);
    } catch (...) {
      errors[static_cast<size_t>(w)] = std::current_exception();
      next = count;
    }
  };
  std::vector<std::thread> pool;
  for (int w = 1; w < threads; ++w) pool.emplace_back(work, w);
  work(0);
  for (auto& th : pool) th.join();
  for (auto& e : errors)
    if (e) std::rethrow_exception(e);
}

}  // namespace safescad::validation::detail
