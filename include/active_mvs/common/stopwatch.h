/// \file
/// Wall-clock timing of the stages of an algorithm (the `timing` structs of its results).
#pragma once

#include <chrono>

namespace active_mvs {
namespace common {

/// Seconds of steady (monotonic) clock since t0.
inline double secondsSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace common
}  // namespace active_mvs
