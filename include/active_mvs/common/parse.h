/// \file
/// Parsing of command-line values for the project's tools.
#pragma once

#include <cstdlib>
#include <sstream>
#include <string>
#include <vector>

namespace active_mvs {
namespace common {

/// Parses the whole of s as a floating-point number; false (and *v unspecified) if s is
/// empty or has trailing characters.
inline bool parseDouble(const char* s, double* v) {
  char* end = nullptr;
  *v = std::strtod(s, &end);
  return end != s && *end == '\0';
}

/// Parses "a,b,c" (each item a whole number as parseDouble takes it) into *out; false for
/// an empty list or a bad item.
inline bool parseDoubleList(const std::string& text, std::vector<double>* out) {
  std::stringstream ss(text);
  std::string item;
  out->clear();
  while (std::getline(ss, item, ',')) {
    double v = 0.0;
    if (!parseDouble(item.c_str(), &v)) return false;
    out->push_back(v);
  }
  return !out->empty();
}

}  // namespace common
}  // namespace active_mvs
