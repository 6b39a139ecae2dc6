// The stage runtime's heap trimmer (stage.hpp): freed pages in the middle of the heap go
// back to the system, which glibc alone does only for the top of the heap.
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <thread>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "safescad/stage.hpp"

namespace safescad {
namespace {

long rss_kib() {
  std::ifstream in("/proc/self/statm");
  long size = 0, resident = 0;
  in >> size >> resident;
  return resident * (sysconf(_SC_PAGESIZE) / 1024);
}

template <class Pred>
bool eventually(Pred p, std::chrono::milliseconds limit) {
  const auto until = std::chrono::steady_clock::now() + limit;
  while (std::chrono::steady_clock::now() < until) {
    if (p()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return p();
}

TEST(HeapTrimmer, GivesTheFreedPagesInsideTheHeapBack) {
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
  GTEST_SKIP() << "a sanitizer's allocator replaces glibc's heap, which malloc_trim trims";
#endif
  // 32 MiB of small blocks, then every block freed but one in 256: the heap's top stays
  // in use, so nothing is trimmed by free() itself, and the holes are whole pages.
  constexpr size_t kBlocks = 300'000, kSize = 112;
  std::vector<char*> blocks(kBlocks);
  for (auto& b : blocks) {
    b = static_cast<char*>(std::malloc(kSize));
    std::memset(b, 1, kSize);
  }
  for (size_t i = 0; i < kBlocks; ++i)
    if (i % 256 != 255) std::free(std::exchange(blocks[i], nullptr));
  const long before = rss_kib();

  HeapTrimmer trimmer(std::chrono::milliseconds(20));
  ASSERT_TRUE(eventually([&] { return trimmer.trims() >= 1; }, std::chrono::seconds(5)));
  const long after = rss_kib();
  std::printf("RSS %ld KiB with the holes, %ld KiB after %llu trim(s), longest %lld us\n", before, after,
              static_cast<unsigned long long>(trimmer.trims()), static_cast<long long>(trimmer.max_us()));
  EXPECT_LT(after, before - 16 * 1024) << "the trim gave back less than half of the 32 MiB freed";
  for (char* b : blocks) std::free(b);
}

TEST(HeapTrimmer, StopsPromptlyAndANonPositivePeriodDoesNothing) {
  const auto t0 = std::chrono::steady_clock::now();
  { HeapTrimmer hourly(std::chrono::hours(1)); }
  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(1)) << "the destructor waited for the period";
  HeapTrimmer off(std::chrono::milliseconds(0));
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  EXPECT_EQ(off.trims(), 0u);
}

}  // namespace
}  // namespace safescad
