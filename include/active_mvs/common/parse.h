/// \file
/// Parsing of command-line values for the project's tools.
#pragma once

#include <cstdlib>

namespace active_mvs {
namespace common {

/// Parses the whole of s as a floating-point number; false (and *v unspecified) if s is
/// empty or has trailing characters.
inline bool parseDouble(const char* s, double* v) {
  char* end = nullptr;
  *v = std::strtod(s, &end);
  return end != s && *end == '\0';
}

}  // namespace common
}  // namespace active_mvs
