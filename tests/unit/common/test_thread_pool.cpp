#include <gtest/gtest.h>

#include <atomic>
#include <set>
#include <stdexcept>
#include <thread>
#include <vector>

#include "safescad/thread_pool.hpp"

using safescad::ThreadPool;

TEST(ThreadPool, EveryIndexExactlyOnceOverManyRuns) {
  ThreadPool pool(4);
  ASSERT_EQ(pool.threads(), 4);
  for (int round = 0; round < 200; ++round) {
    const int n = round % 37 * 13;  // 0 (nothing to do) and sizes below, at and above the chunk
    const int chunk = 1 + round % 9;
    std::vector<std::atomic<int>> hits(static_cast<size_t>(n));
    std::atomic<int> bad_thread{0};
    pool.run(
        n,
        [&](int t, int i) {
          if (t < 0 || t >= pool.threads()) ++bad_thread;
          ++hits[static_cast<size_t>(i)];
        },
        chunk);
    EXPECT_EQ(bad_thread.load(), 0);
    for (int i = 0; i < n; ++i) ASSERT_EQ(hits[static_cast<size_t>(i)].load(), 1) << "round " << round << " i " << i;
  }
}

TEST(ThreadPool, WorkersPersistAcrossRuns) {
  ThreadPool pool(3);
  std::set<std::thread::id> seen;
  std::mutex m;
  for (int round = 0; round < 50; ++round)
    pool.run(64, [&](int, int) {
      std::lock_guard<std::mutex> g(m);
      seen.insert(std::this_thread::get_id());
    });
  // The caller and the two workers, never new threads per run.
  EXPECT_LE(seen.size(), 3u);
  EXPECT_TRUE(seen.count(std::this_thread::get_id()));
}

TEST(ThreadPool, OneThreadRunsInlineInOrder) {
  ThreadPool pool(1);
  EXPECT_EQ(pool.threads(), 1);
  EXPECT_EQ(ThreadPool(0).threads(), 1);
  std::vector<int> order;
  pool.run(
      10,
      [&](int t, int i) {
        EXPECT_EQ(t, 0);
        order.push_back(i);
      },
      4);
  EXPECT_EQ(order, (std::vector<int>{0, 1, 2, 3, 4, 5, 6, 7, 8, 9}));
  const auto caller = std::this_thread::get_id();
  pool.run(3, [&](int, int) { EXPECT_EQ(std::this_thread::get_id(), caller); });
  EXPECT_THROW(pool.run(3,
                        [](int, int i) {
                          if (i == 1) throw std::runtime_error("inline");
                        }),
               std::runtime_error);
}

TEST(ThreadPool, AWorkersExceptionReachesTheCallerAndThePoolStaysUsable) {
  ThreadPool pool(4);
  const auto caller = std::this_thread::get_id();
  for (int round = 0; round < 20; ++round) {
    std::atomic<int> calls{0};
    try {
      pool.run(1000, [&](int, int i) {
        ++calls;
        // Thrown on a worker thread (not the caller) wherever possible.
        if (i >= 500 && std::this_thread::get_id() != caller) throw std::runtime_error("worker " + std::to_string(i));
        if (i == 999) throw std::runtime_error("caller " + std::to_string(i));
      });
      ADD_FAILURE() << "no exception";
    } catch (const std::runtime_error& e) {
      const std::string what = e.what();
      EXPECT_TRUE(what.rfind("worker ", 0) == 0 || what.rfind("caller ", 0) == 0) << what;
    }
    EXPECT_LE(calls.load(), 1000);
    // Afterwards every index is visited again, exactly once.
    std::vector<std::atomic<int>> hits(300);
    pool.run(
        300, [&](int, int i) { ++hits[static_cast<size_t>(i)]; }, 8);
    for (auto& h : hits) ASSERT_EQ(h.load(), 1);
  }
}

TEST(ThreadPool, AnExceptionStopsFurtherChunks) {
  ThreadPool pool(2);
  std::atomic<int> calls{0};
  EXPECT_THROW(pool.run(1'000'000,
                        [&](int, int) {
                          ++calls;
                          throw std::logic_error("first");
                        }),
               std::logic_error);
  // Each of the two threads throws on its first index and takes no more.
  EXPECT_LE(calls.load(), 2);
}
