/// \file
/// The project's one parallel-for: loops split over a few std::threads that start and join
/// within the call (no pool: the loops here run for milliseconds to seconds, so starting a
/// thread, some 20 us, does not count). Thread 0 is always the calling thread. A body must
/// not throw (an exception on a worker thread ends the process, as for any std::thread).
///
/// Three shapes, for the three kinds of loop in the modules:
/// - parallelFor: items interleaved over the threads (thread t takes t, t + n_threads, ...),
///   so that busy and idle parts of an image or a map are shared evenly;
/// - parallelForRanges: one contiguous range per thread, for loops whose body wants a
///   range (a local accumulator, a sliding window);
/// - runOnThreads: n workers at once, for loops that share their own work queue.
#pragma once

#include <algorithm>
#include <cstddef>
#include <thread>
#include <vector>

namespace active_mvs {
namespace common {

/// Runs worker(thread) for thread = 0 .. n_threads - 1 at the same time (thread 0 on the
/// calling thread, which returns when all are done). n_threads < 1 counts as 1.
template <typename Worker>
void runOnThreads(int n_threads, const Worker& worker) {
  std::vector<std::thread> threads;
  threads.reserve(static_cast<std::size_t>(std::max(0, n_threads - 1)));
  for (int t = 1; t < n_threads; ++t) threads.emplace_back([&worker, t]() { worker(t); });
  worker(0);
  for (std::thread& th : threads) th.join();
}

/// Runs body(k, thread) for k in [0, n), thread t in [0, n_threads) taking k = t,
/// t + n_threads, ... Items must be independent. Serial (thread 0) when n_threads <= 1 or
/// n < 2. Index is the loop's integer type (int rows, std::size_t items).
template <typename Index, typename Body>
void parallelFor(Index n, int n_threads, const Body& body) {
  if (n_threads <= 1 || n < 2) {
    for (Index k = 0; k < n; ++k) body(k, 0);
    return;
  }
  runOnThreads(n_threads, [&](int t) {
    for (Index k = static_cast<Index>(t); k < n; k += static_cast<Index>(n_threads)) body(k, t);
  });
}

/// Runs body(begin, end, thread) over [0, n) split into n_threads contiguous ranges of
/// ceil(n / n_threads) items (the last ones may be shorter or empty). One range [0, n) on
/// thread 0 when n_threads <= 1 or n < min_n (too little work for the threads).
template <typename Body>
void parallelForRanges(std::size_t n, int n_threads, std::size_t min_n, const Body& body) {
  if (n_threads <= 1 || n < min_n) {
    body(std::size_t{0}, n, 0);
    return;
  }
  const std::size_t chunk = (n + n_threads - 1) / n_threads;
  runOnThreads(n_threads, [&](int t) {
    const std::size_t b = std::min(n, t * chunk), e = std::min(n, b + chunk);
    body(b, e, t);
  });
}

}  // namespace common
}  // namespace active_mvs
