// GTSPLIB reader, see include/active_mvs/planning/gtsp_io.h.
#include "active_mvs/planning/gtsp_io.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <fstream>
#include <sstream>
#include <vector>

namespace active_mvs {
namespace planning {

namespace {

std::string trim(const std::string& s) {
  size_t a = 0, b = s.size();
  while (a < b && std::isspace(static_cast<unsigned char>(s[a]))) ++a;
  while (b > a && std::isspace(static_cast<unsigned char>(s[b - 1]))) --b;
  return s.substr(a, b - a);
}

std::string upper(std::string s) {
  for (char& c : s) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  return s;
}

/// Splits a TYPE value into its problem type, upper-cased, and an optional note in
/// parentheses after it, as GTSPLIB collections write them ("GTSP (M.~Hofmeister)"). False
/// when anything else follows the type, or the type is none of GTSP, AGTSP, TSP, ATSP (a TSP
/// or ATSP file is read as a GTSP through its GTSP_SETS, which the reader requires).
bool parseType(const std::string& value, std::string* type, std::string* note) {
  const std::string v = trim(value);
  const size_t open = v.find('(');
  *type = upper(trim(v.substr(0, open)));
  note->clear();
  if (open != std::string::npos) {
    if (v.back() != ')') return false;
    *note = trim(v.substr(open + 1, v.size() - open - 2));
  }
  return *type == "GTSP" || *type == "AGTSP" || *type == "TSP" || *type == "ATSP";
}

/// Token stream over the lines of the file that remembers each token's line.
class Lexer {
 public:
  Lexer(std::istream& in) : in_(in) {}
  /// Next raw line (for the header); false at end of input.
  bool nextLine(std::string* line) {
    if (!std::getline(in_, *line)) return false;
    ++line_;
    if (!line->empty() && line->back() == '\r') line->pop_back();
    return true;
  }
  /// Next whitespace-separated token; false at end of input.
  bool nextToken(std::string* tok) {
    while (true) {
      while (pos_ < buf_.size() && std::isspace(static_cast<unsigned char>(buf_[pos_]))) ++pos_;
      if (pos_ < buf_.size()) break;
      if (!nextLine(&buf_)) return false;
      pos_ = 0;
      token_line_ = line_;
    }
    const size_t a = pos_;
    while (pos_ < buf_.size() && !std::isspace(static_cast<unsigned char>(buf_[pos_]))) ++pos_;
    *tok = buf_.substr(a, pos_ - a);
    token_line_ = line_;
    return true;
  }
  /// True if the rest of the current token buffer is empty (tokens are line-aligned).
  bool lineDone() {
    while (pos_ < buf_.size() && std::isspace(static_cast<unsigned char>(buf_[pos_]))) ++pos_;
    return pos_ >= buf_.size();
  }
  /// Pushes a header line back into the token buffer.
  void startTokensAt(const std::string& rest) {
    buf_ = rest;
    pos_ = 0;
    token_line_ = line_;
  }
  int line() const { return line_; }
  int tokenLine() const { return token_line_; }

 private:
  std::istream& in_;
  std::string buf_;
  size_t pos_ = 0;
  int line_ = 0;
  int token_line_ = 0;
};

bool parseDouble(const std::string& s, double* v) {
  if (s.empty()) return false;
  char* end = nullptr;
  *v = std::strtod(s.c_str(), &end);
  return end == s.c_str() + s.size() && std::isfinite(*v);
}

bool parseInt(const std::string& s, long* v) {
  if (s.empty()) return false;
  char* end = nullptr;
  *v = std::strtol(s.c_str(), &end, 10);
  return end == s.c_str() + s.size();
}

double nint(double x) { return std::floor(x + 0.5); }

}  // namespace

bool parseGtsplib(std::istream& input, const std::string& source_name, GtspInstance* out,
                  std::string* error) {
  Lexer lex(input);
  int err_line = 0;
  auto fail = [&](int line, const std::string& msg) {
    if (error) *error = source_name + ":" + std::to_string(line) + ": " + msg;
    return false;
  };
  *out = GtspInstance();
  long dimension = -1, num_sets = -1;
  std::string weight_type, weight_format;
  std::vector<double> xs, ys, zs;
  bool have_coords = false, have_weights = false, have_sets = false;
  std::vector<double> weights;  // raw explicit weights in file order
  std::vector<std::vector<int>> sets;
  std::string line;
  int weights_line = 0;
  (void)err_line;
  while (lex.nextLine(&line)) {
    const std::string t = trim(line);
    if (t.empty()) continue;
    std::string key, value;
    const size_t colon = t.find(':');
    if (colon != std::string::npos) {
      key = upper(trim(t.substr(0, colon)));
      value = trim(t.substr(colon + 1));
    } else {
      key = upper(t);
    }
    const int here = lex.line();
    if (key == "EOF") break;
    if (key == "NAME") {
      out->name = value;
    } else if (key == "TYPE") {
      if (!parseType(value, &out->type, &out->type_note))
        return fail(here, "unsupported TYPE '" + value +
                              "' (expected GTSP, AGTSP, TSP or ATSP, optionally followed by a "
                              "note in parentheses)");
    } else if (key == "COMMENT") {
      out->comment = value;
    } else if (key == "DIMENSION") {
      if (!parseInt(value, &dimension) || dimension <= 0 || dimension > 100000)
        return fail(here, "DIMENSION must be a positive integer (got '" + value + "')");
    } else if (key == "GTSP_SETS") {
      if (!parseInt(value, &num_sets) || num_sets <= 0)
        return fail(here, "GTSP_SETS must be a positive integer (got '" + value + "')");
    } else if (key == "EDGE_WEIGHT_TYPE") {
      weight_type = upper(value);
      if (weight_type != "EUC_2D" && weight_type != "CEIL_2D" && weight_type != "EUC_3D" &&
          weight_type != "ATT" && weight_type != "EXPLICIT")
        return fail(here, "unsupported EDGE_WEIGHT_TYPE '" + value + "'");
    } else if (key == "EDGE_WEIGHT_FORMAT") {
      weight_format = upper(value);
      if (weight_format != "FULL_MATRIX" && weight_format != "UPPER_DIAG_ROW" &&
          weight_format != "LOWER_DIAG_ROW" && weight_format != "UPPER_ROW" &&
          weight_format != "LOWER_ROW")
        return fail(here, "unsupported EDGE_WEIGHT_FORMAT '" + value + "'");
    } else if (key == "DISPLAY_DATA_TYPE" || key == "NODE_COORD_TYPE") {
      // informational
    } else if (key == "NODE_COORD_SECTION") {
      if (dimension <= 0) return fail(here, "NODE_COORD_SECTION before DIMENSION");
      const bool three = weight_type == "EUC_3D";
      xs.assign(dimension, 0.0);
      ys.assign(dimension, 0.0);
      zs.assign(dimension, 0.0);
      std::vector<char> seen(dimension, 0);
      std::string tok;
      lex.startTokensAt(value);
      for (long k = 0; k < dimension; ++k) {
        long id;
        double c[3] = {0, 0, 0};
        if (!lex.nextToken(&tok))
          return fail(lex.line(), "unexpected end of file in NODE_COORD_SECTION");
        if (!parseInt(tok, &id) || id < 1 || id > dimension)
          return fail(lex.tokenLine(),
                      "bad node id '" + tok + "' (expected 1.." + std::to_string(dimension) + ")");
        if (seen[id - 1]) return fail(lex.tokenLine(), "node " + tok + " given twice");
        seen[id - 1] = 1;
        for (int d = 0; d < (three ? 3 : 2); ++d) {
          if (!lex.nextToken(&tok))
            return fail(lex.line(), "unexpected end of file in NODE_COORD_SECTION");
          if (!parseDouble(tok, &c[d]))
            return fail(lex.tokenLine(), "bad coordinate '" + tok + "'");
        }
        if (!lex.lineDone()) return fail(lex.tokenLine(), "extra values after the coordinates");
        xs[id - 1] = c[0];
        ys[id - 1] = c[1];
        zs[id - 1] = c[2];
      }
      have_coords = true;
    } else if (key == "EDGE_WEIGHT_SECTION") {
      if (dimension <= 0) return fail(here, "EDGE_WEIGHT_SECTION before DIMENSION");
      if (weight_format.empty())
        return fail(here, "EDGE_WEIGHT_SECTION without EDGE_WEIGHT_FORMAT");
      const long n = dimension;
      long count = 0;
      if (weight_format == "FULL_MATRIX")
        count = n * n;
      else if (weight_format == "UPPER_DIAG_ROW" || weight_format == "LOWER_DIAG_ROW")
        count = n * (n + 1) / 2;
      else
        count = n * (n - 1) / 2;
      weights.resize(count);
      weights_line = here;
      std::string tok;
      lex.startTokensAt(value);
      for (long k = 0; k < count; ++k) {
        if (!lex.nextToken(&tok))
          return fail(lex.line(), "unexpected end of file in EDGE_WEIGHT_SECTION (read " +
                                      std::to_string(k) + " of " + std::to_string(count) +
                                      " weights)");
        if (!parseDouble(tok, &weights[k]))
          return fail(lex.tokenLine(), "bad edge weight '" + tok + "'");
      }
      if (!lex.lineDone())
        return fail(lex.tokenLine(), "more edge weights than " + weight_format + " needs");
      have_weights = true;
    } else if (key == "GTSP_SET_SECTION") {
      if (dimension <= 0 || num_sets <= 0)
        return fail(here, "GTSP_SET_SECTION before DIMENSION and GTSP_SETS");
      sets.assign(num_sets, {});
      std::vector<char> seen_set(num_sets, 0);
      std::string tok;
      lex.startTokensAt(value);
      for (long k = 0; k < num_sets; ++k) {
        long id;
        if (!lex.nextToken(&tok))
          return fail(lex.line(), "unexpected end of file in GTSP_SET_SECTION");
        if (!parseInt(tok, &id) || id < 1 || id > num_sets)
          return fail(lex.tokenLine(),
                      "bad set id '" + tok + "' (expected 1.." + std::to_string(num_sets) + ")");
        if (seen_set[id - 1]) return fail(lex.tokenLine(), "set " + tok + " given twice");
        seen_set[id - 1] = 1;
        while (true) {
          long v;
          if (!lex.nextToken(&tok))
            return fail(lex.line(),
                        "unexpected end of file in set " + std::to_string(id) + " (missing -1)");
          if (!parseInt(tok, &v)) return fail(lex.tokenLine(), "bad node '" + tok + "' in set");
          if (v == -1) break;
          if (v < 1 || v > dimension)
            return fail(lex.tokenLine(),
                        "node " + tok + " out of range 1.." + std::to_string(dimension));
          sets[id - 1].push_back(static_cast<int>(v - 1));
        }
        if (sets[id - 1].empty())
          return fail(lex.tokenLine(), "set " + std::to_string(id) + " is empty");
      }
      have_sets = true;
    } else {
      return fail(here, "unknown keyword '" + key + "'");
    }
  }
  const int last = lex.line();
  if (dimension <= 0) return fail(last, "missing DIMENSION");
  if (num_sets <= 0) return fail(last, "missing GTSP_SETS");
  if (weight_type.empty()) return fail(last, "missing EDGE_WEIGHT_TYPE");
  if (!have_sets) return fail(last, "missing GTSP_SET_SECTION");
  if (weight_type == "EXPLICIT" && !have_weights) return fail(last, "missing EDGE_WEIGHT_SECTION");
  if (weight_type != "EXPLICIT" && !have_coords) return fail(last, "missing NODE_COORD_SECTION");

  const long n = dimension;
  GtspProblem& p = out->problem;
  p.num_nodes = static_cast<int>(n);
  p.cost_matrix.assign(static_cast<size_t>(n) * n, 0.0);
  auto at = [&](long i, long j) -> double& {
    return p.cost_matrix[static_cast<size_t>(i) * n + j];
  };
  if (weight_type == "EXPLICIT") {
    long k = 0;
    if (weight_format == "FULL_MATRIX") {
      for (long i = 0; i < n; ++i)
        for (long j = 0; j < n; ++j) at(i, j) = weights[k++];
    } else {
      const bool upper_tri = weight_format == "UPPER_DIAG_ROW" || weight_format == "UPPER_ROW";
      const bool diag = weight_format == "UPPER_DIAG_ROW" || weight_format == "LOWER_DIAG_ROW";
      for (long i = 0; i < n; ++i) {
        const long j0 = upper_tri ? (diag ? i : i + 1) : 0;
        const long j1 = upper_tri ? n : (diag ? i + 1 : i);
        for (long j = j0; j < j1; ++j) {
          at(i, j) = weights[k];
          at(j, i) = weights[k];
          ++k;
        }
      }
    }
    (void)weights_line;
  } else {
    for (long i = 0; i < n; ++i)
      for (long j = 0; j < n; ++j) {
        const double dx = xs[i] - xs[j], dy = ys[i] - ys[j], dz = zs[i] - zs[j];
        double d;
        if (weight_type == "EUC_2D")
          d = nint(std::sqrt(dx * dx + dy * dy));
        else if (weight_type == "EUC_3D")
          d = nint(std::sqrt(dx * dx + dy * dy + dz * dz));
        else if (weight_type == "CEIL_2D")
          d = std::ceil(std::sqrt(dx * dx + dy * dy));
        else {  // ATT pseudo-Euclidean
          const double r = std::sqrt((dx * dx + dy * dy) / 10.0);
          const double tr = nint(r);
          d = tr < r ? tr + 1.0 : tr;
        }
        at(i, j) = d;
      }
  }
  p.clusters = std::move(sets);
  std::string why;
  if (!p.isValid(&why)) return fail(last, why);
  return true;
}

bool readGtsplib(const std::string& path, GtspInstance* out, std::string* error) {
  std::ifstream f(path);
  if (!f) {
    if (error) *error = path + ":0: cannot open file";
    return false;
  }
  return parseGtsplib(f, path, out, error);
}

}  // namespace planning
}  // namespace active_mvs
