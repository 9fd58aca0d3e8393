/// \file
/// The one way a `Config::isValid(std::string* why)` reports a broken constraint (STYLE.md
/// habit 3): `if (!(rate_hz > 0.0)) return common::invalid(why, "rate_hz must be > 0");`.
/// Every isValid takes a nullable why: callers that only need the verdict pass nullptr.
#pragma once

#include <string>

namespace active_mvs {
namespace common {

/// Names the broken constraint in *why (unless why is null) and returns false.
inline bool invalid(std::string* why, const std::string& reason) {
  if (why != nullptr) *why = reason;
  return false;
}

}  // namespace common
}  // namespace active_mvs
