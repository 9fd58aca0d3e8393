/// \file
/// Internal helper of the depth module: a row loop split over a few std::threads.
#pragma once

#include <thread>
#include <vector>

namespace active_mvs {
namespace depth {
namespace internal {

/// Runs body(row, thread) for rows [0, rows) on n_threads threads (rows interleaved, so
/// that busy and idle image parts are shared evenly). Rows must be independent.
template <typename Body>
void parallelRows(int rows, int n_threads, const Body& body) {
  if (n_threads <= 1 || rows < 2) {
    for (int r = 0; r < rows; ++r) body(r, 0);
    return;
  }
  std::vector<std::thread> threads;
  threads.reserve(n_threads);
  for (int t = 0; t < n_threads; ++t) {
    threads.emplace_back([&, t]() {
      for (int r = t; r < rows; r += n_threads) body(r, t);
    });
  }
  for (auto& th : threads) th.join();
}

}  // namespace internal
}  // namespace depth
}  // namespace active_mvs
