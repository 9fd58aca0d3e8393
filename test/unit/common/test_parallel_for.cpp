// Tests of common/parallel_for.h: every item once, on the promised thread, serial cases.
#include <atomic>
#include <mutex>
#include <set>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "active_mvs/common/parallel_for.h"

namespace c = active_mvs::common;

TEST(ParallelFor, InterleavedVisitsEachItemOnceOnItsThread) {
  for (const int n_threads : {1, 2, 3, 8}) {
    const int n = 101;
    std::vector<int> count(n, 0), thread_of(n, -1);
    c::parallelFor(n, n_threads, [&](int k, int t) {
      ++count[k];  // each k is written by one thread only
      thread_of[k] = t;
    });
    for (int k = 0; k < n; ++k) {
      EXPECT_EQ(count[k], 1) << k;
      EXPECT_EQ(thread_of[k], n_threads <= 1 ? 0 : k % n_threads) << k;
    }
  }
  // Unsigned indices, no items, a single item.
  std::size_t calls = 0;
  c::parallelFor(std::size_t{0}, 4, [&](std::size_t, int) { ++calls; });
  EXPECT_EQ(calls, 0u);
  c::parallelFor(std::size_t{1}, 4, [&](std::size_t k, int t) {
    EXPECT_EQ(k, 0u);
    EXPECT_EQ(t, 0);
    ++calls;
  });
  EXPECT_EQ(calls, 1u);
}

TEST(ParallelFor, RangesCoverTheItemsContiguously) {
  const std::size_t n = 1000;
  std::vector<int> count(n, 0);
  std::mutex mutex;
  std::set<int> threads;
  c::parallelForRanges(n, 3, 10, [&](std::size_t b, std::size_t e, int t) {
    EXPECT_EQ(b, std::min(n, t * std::size_t{334}));
    for (std::size_t k = b; k < e; ++k) ++count[k];
    std::lock_guard<std::mutex> lock(mutex);
    threads.insert(t);
  });
  for (std::size_t k = 0; k < n; ++k) EXPECT_EQ(count[k], 1) << k;
  EXPECT_EQ(threads, (std::set<int>{0, 1, 2}));
  // Below min_n: one range on thread 0.
  int calls = 0;
  c::parallelForRanges(9, 4, 10, [&](std::size_t b, std::size_t e, int t) {
    EXPECT_EQ(b, 0u);
    EXPECT_EQ(e, 9u);
    EXPECT_EQ(t, 0);
    ++calls;
  });
  EXPECT_EQ(calls, 1);
}

TEST(ParallelFor, RunOnThreadsRunsThreadZeroOnTheCaller) {
  const std::thread::id caller = std::this_thread::get_id();
  std::atomic<int> sum{0};
  std::atomic<bool> zero_on_caller{false};
  // The workers run at the same time: each waits for all to have started.
  std::atomic<int> started{0};
  c::runOnThreads(4, [&](int t) {
    ++started;
    while (started.load() < 4) std::this_thread::yield();
    sum += t;
    if (t == 0) zero_on_caller = std::this_thread::get_id() == caller;
  });
  EXPECT_EQ(sum.load(), 0 + 1 + 2 + 3);
  EXPECT_TRUE(zero_on_caller.load());
  int runs = 0;
  c::runOnThreads(0, [&](int t) {
    EXPECT_EQ(t, 0);
    ++runs;
  });
  EXPECT_EQ(runs, 1);
}
