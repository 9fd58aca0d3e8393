#include "active_mvs/common/ply.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>

namespace active_mvs {
namespace common {
namespace {

enum class Format { kAscii, kBinaryLe, kBinaryBe };

enum class Type { kInt8, kUint8, kInt16, kUint16, kInt32, kUint32, kFloat32, kFloat64 };

bool parseType(const std::string& s, Type* t) {
  if (s == "char" || s == "int8")
    *t = Type::kInt8;
  else if (s == "uchar" || s == "uint8")
    *t = Type::kUint8;
  else if (s == "short" || s == "int16")
    *t = Type::kInt16;
  else if (s == "ushort" || s == "uint16")
    *t = Type::kUint16;
  else if (s == "int" || s == "int32")
    *t = Type::kInt32;
  else if (s == "uint" || s == "uint32")
    *t = Type::kUint32;
  else if (s == "float" || s == "float32")
    *t = Type::kFloat32;
  else if (s == "double" || s == "float64")
    *t = Type::kFloat64;
  else
    return false;
  return true;
}

std::size_t typeSize(Type t) {
  switch (t) {
    case Type::kInt8:
    case Type::kUint8:
      return 1;
    case Type::kInt16:
    case Type::kUint16:
      return 2;
    case Type::kInt32:
    case Type::kUint32:
    case Type::kFloat32:
      return 4;
    case Type::kFloat64:
      return 8;
  }
  return 1;
}

struct Property {
  std::string name;
  Type type = Type::kFloat32;
  bool is_list = false;
  Type count_type = Type::kUint8;
};

struct Element {
  std::string name;
  std::uint64_t count = 0;
  std::vector<Property> properties;
};

/// Reads values from the body of the file, ascii or binary, with position for messages.
class BodyReader {
 public:
  BodyReader(const std::string& bytes, std::size_t start, Format format)
      : bytes_(bytes), pos_(start), format_(format) {}

  bool read(Type t, double* v) {
    if (format_ == Format::kAscii) return readAscii(v);
    const std::size_t n = typeSize(t);
    if (pos_ + n > bytes_.size()) return false;
    unsigned char b[8];
    std::memcpy(b, bytes_.data() + pos_, n);
    pos_ += n;
    if (format_ == Format::kBinaryBe) {
      for (std::size_t i = 0; i < n / 2; ++i) std::swap(b[i], b[n - 1 - i]);
    }
    // The host is little-endian (x86, ARM as Debian runs them); checked in writePly too.
    switch (t) {
      case Type::kInt8: {
        std::int8_t x;
        std::memcpy(&x, b, 1);
        *v = x;
        break;
      }
      case Type::kUint8:
        *v = b[0];
        break;
      case Type::kInt16: {
        std::int16_t x;
        std::memcpy(&x, b, 2);
        *v = x;
        break;
      }
      case Type::kUint16: {
        std::uint16_t x;
        std::memcpy(&x, b, 2);
        *v = x;
        break;
      }
      case Type::kInt32: {
        std::int32_t x;
        std::memcpy(&x, b, 4);
        *v = x;
        break;
      }
      case Type::kUint32: {
        std::uint32_t x;
        std::memcpy(&x, b, 4);
        *v = x;
        break;
      }
      case Type::kFloat32: {
        float x;
        std::memcpy(&x, b, 4);
        *v = x;
        break;
      }
      case Type::kFloat64: {
        double x;
        std::memcpy(&x, b, 8);
        *v = x;
        break;
      }
    }
    return true;
  }

  /// Ascii: the line of the current position (1-based, counting header lines).
  std::size_t line() const { return line_; }
  void setLine(std::size_t l) { line_ = l; }
  std::size_t remaining() const { return bytes_.size() - pos_; }

 private:
  bool readAscii(double* v) {
    while (pos_ < bytes_.size() && std::isspace(static_cast<unsigned char>(bytes_[pos_]))) {
      if (bytes_[pos_] == '\n') ++line_;
      ++pos_;
    }
    if (pos_ >= bytes_.size()) return false;
    std::size_t end = pos_;
    while (end < bytes_.size() && !std::isspace(static_cast<unsigned char>(bytes_[end]))) ++end;
    const std::string token = bytes_.substr(pos_, end - pos_);
    pos_ = end;
    char* stop = nullptr;
    *v = std::strtod(token.c_str(), &stop);
    return stop != nullptr && *stop == '\0' && !token.empty();
  }

  const std::string& bytes_;
  std::size_t pos_;
  Format format_;
  std::size_t line_ = 1;
};

void putLe(std::ostream& out, const void* p, std::size_t n) {
  out.write(static_cast<const char*>(p), static_cast<std::streamsize>(n));
}

bool hostIsLittleEndian() {
  const std::uint16_t one = 1;
  unsigned char b;
  std::memcpy(&b, &one, 1);
  return b == 1;
}

}  // namespace

const std::vector<float>* PlyData::scalar(const std::string& name) const {
  for (const auto& [n, values] : vertex_scalars) {
    if (n == name) return &values;
  }
  return nullptr;
}

bool parsePly(const std::string& bytes, const std::string& name, PlyData* data, std::string* why) {
  auto fail = [&](const std::string& msg) {
    if (why != nullptr) *why = name + ": " + msg;
    return false;
  };
  *data = PlyData();
  // Header.
  std::size_t pos = 0, line_no = 0;
  Format format = Format::kAscii;
  bool have_format = false, ended = false;
  std::vector<Element> elements;
  while (pos < bytes.size() && !ended) {
    std::size_t eol = bytes.find('\n', pos);
    if (eol == std::string::npos) return fail("the header has no end_header line");
    std::string line = bytes.substr(pos, eol - pos);
    pos = eol + 1;
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::istringstream s(line);
    std::string keyword;
    s >> keyword;
    auto bad = [&](const std::string& what) {
      return fail("header line " + std::to_string(line_no) + ": " + what + " ('" + line + "')");
    };
    if (line_no == 1) {
      if (keyword != "ply") return bad("the first line must be 'ply'");
      continue;
    }
    if (keyword.empty()) continue;
    if (keyword == "format") {
      std::string f, version;
      s >> f >> version;
      if (f == "ascii")
        format = Format::kAscii;
      else if (f == "binary_little_endian")
        format = Format::kBinaryLe;
      else if (f == "binary_big_endian")
        format = Format::kBinaryBe;
      else
        return bad("unknown format '" + f + "'");
      have_format = true;
    } else if (keyword == "comment" || keyword == "obj_info") {
      const std::size_t at = line.find(keyword) + keyword.size();
      data->comments.push_back(at < line.size() ? line.substr(at + 1) : std::string());
    } else if (keyword == "element") {
      Element e;
      long long count = -1;
      s >> e.name >> count;
      if (e.name.empty() || !s || count < 0) return bad("expected 'element NAME COUNT'");
      e.count = static_cast<std::uint64_t>(count);
      elements.push_back(e);
    } else if (keyword == "property") {
      if (elements.empty()) return bad("a property before any element");
      Property p;
      std::string t;
      s >> t;
      if (t == "list") {
        std::string ct, it;
        s >> ct >> it >> p.name;
        p.is_list = true;
        if (!parseType(ct, &p.count_type) || !parseType(it, &p.type) || p.name.empty())
          return bad("expected 'property list COUNT_TYPE INDEX_TYPE NAME'");
      } else {
        s >> p.name;
        if (!parseType(t, &p.type) || p.name.empty())
          return bad("expected 'property TYPE NAME' with a PLY scalar type");
      }
      elements.back().properties.push_back(p);
    } else if (keyword == "end_header") {
      ended = true;
    } else {
      return bad("unknown keyword '" + keyword + "'");
    }
  }
  if (!ended) return fail("the header has no end_header line");
  if (!have_format) return fail("the header has no format line");

  // Plausibility of the counts before allocating anything: every element takes at least
  // one byte (binary: the sum of its fixed sizes; ascii: two characters per value).
  const std::size_t body = bytes.size() - pos;
  for (const Element& e : elements) {
    std::size_t min_bytes = 0;
    for (const Property& p : e.properties)
      min_bytes += format == Format::kAscii ? 2 : typeSize(p.is_list ? p.count_type : p.type);
    if (min_bytes > 0 && e.count > body / min_bytes + 1) {
      std::ostringstream m;
      m << "element " << e.name << " declares " << e.count << " entries but only " << body
        << " bytes follow the header (truncated)";
      return fail(m.str());
    }
  }

  BodyReader in(bytes, pos, format);
  in.setLine(line_no + 1);
  bool have_vertices = false;
  for (const Element& e : elements) {
    const bool is_vertex = e.name == "vertex";
    const bool is_face = e.name == "face";
    int ix = -1, iy = -1, iz = -1, inx = -1, iny = -1, inz = -1, ir = -1, ig = -1, ib = -1;
    int iface = -1;
    std::vector<int> scalar_slot(e.properties.size(), -1);
    for (std::size_t k = 0; k < e.properties.size(); ++k) {
      const Property& p = e.properties[k];
      const int ki = static_cast<int>(k);
      if (is_face && p.is_list && (p.name == "vertex_indices" || p.name == "vertex_index"))
        iface = ki;
      if (!is_vertex || p.is_list) continue;
      if (p.name == "x")
        ix = ki;
      else if (p.name == "y")
        iy = ki;
      else if (p.name == "z")
        iz = ki;
      else if (p.name == "nx")
        inx = ki;
      else if (p.name == "ny")
        iny = ki;
      else if (p.name == "nz")
        inz = ki;
      else if (p.name == "red" || p.name == "r")
        ir = ki;
      else if (p.name == "green" || p.name == "g")
        ig = ki;
      else if (p.name == "blue" || p.name == "b")
        ib = ki;
      else {
        scalar_slot[k] = static_cast<int>(data->vertex_scalars.size());
        data->vertex_scalars.emplace_back(p.name, std::vector<float>());
      }
    }
    if (is_vertex) {
      if (ix < 0 || iy < 0 || iz < 0) return fail("element vertex has no x, y and z properties");
      have_vertices = true;
      data->positions.reserve(e.count);
      if (inx >= 0 && iny >= 0 && inz >= 0) data->normals.reserve(e.count);
      if (ir >= 0 && ig >= 0 && ib >= 0) data->colors_rgb.reserve(e.count);
      for (auto& [n, v] : data->vertex_scalars) v.reserve(e.count);
    }
    const bool has_normals = inx >= 0 && iny >= 0 && inz >= 0;
    const bool has_colors = ir >= 0 && ig >= 0 && ib >= 0;
    std::vector<double> values(e.properties.size(), 0.0);
    std::vector<double> list;
    for (std::uint64_t i = 0; i < e.count; ++i) {
      auto bad = [&](const std::string& what) {
        std::ostringstream m;
        m << "element " << e.name << " " << i;
        if (format == Format::kAscii) m << " (line " << in.line() << ")";
        m << ": " << what;
        return fail(m.str());
      };
      for (std::size_t k = 0; k < e.properties.size(); ++k) {
        const Property& p = e.properties[k];
        if (!p.is_list) {
          if (!in.read(p.type, &values[k]))
            return bad("cannot read property " + p.name + " (truncated or not a number)");
          continue;
        }
        double n = 0.0;
        if (!in.read(p.count_type, &n) || !(n >= 0.0) || n != std::floor(n) || n > 1e6)
          return bad("bad list length of property " + p.name);
        list.resize(static_cast<std::size_t>(n));
        for (double& v : list) {
          if (!in.read(p.type, &v)) return bad("cannot read list " + p.name + " (truncated)");
        }
        if (static_cast<int>(k) == iface) {
          if (list.size() < 3) return bad("a face with fewer than 3 vertices");
          for (double v : list) {
            if (!(v >= 0.0) || v != std::floor(v) ||
                v >= static_cast<double>(data->positions.size()))
              return bad("vertex index " + std::to_string(static_cast<long long>(v)) +
                         " out of range (" + std::to_string(data->positions.size()) + " vertices)");
          }
          for (std::size_t t = 1; t + 1 < list.size(); ++t) {
            data->triangles.push_back({static_cast<std::uint32_t>(list[0]),
                                       static_cast<std::uint32_t>(list[t]),
                                       static_cast<std::uint32_t>(list[t + 1])});
          }
        }
      }
      if (!is_vertex) continue;
      const Eigen::Vector3f p(static_cast<float>(values[ix]), static_cast<float>(values[iy]),
                              static_cast<float>(values[iz]));
      if (!p.allFinite()) return bad("non-finite position");
      data->positions.push_back(p);
      if (has_normals)
        data->normals.emplace_back(static_cast<float>(values[inx]), static_cast<float>(values[iny]),
                                   static_cast<float>(values[inz]));
      if (has_colors) {
        auto c = [](double v) {
          return static_cast<std::uint8_t>(std::min(255.0, std::max(0.0, std::round(v))));
        };
        data->colors_rgb.push_back({c(values[ir]), c(values[ig]), c(values[ib])});
      }
      for (std::size_t k = 0; k < e.properties.size(); ++k) {
        if (scalar_slot[k] >= 0)
          data->vertex_scalars[scalar_slot[k]].second.push_back(static_cast<float>(values[k]));
      }
    }
    if (is_face && iface < 0 && e.count > 0) return fail("element face has no vertex_indices list");
  }
  if (!have_vertices) return fail("the file has no vertex element");
  return true;
}

bool readPly(const std::string& path, PlyData* data, std::string* why) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    if (why != nullptr) *why = "cannot open '" + path + "'";
    return false;
  }
  std::ostringstream s;
  s << in.rdbuf();
  return parsePly(s.str(), path, data, why);
}

bool writePly(const std::string& path, const PlyData& data, std::string* why) {
  auto fail = [&](const std::string& msg) {
    if (why != nullptr) *why = path + ": " + msg;
    return false;
  };
  const std::size_t n = data.positions.size();
  if (!data.normals.empty() && data.normals.size() != n)
    return fail("normals must be empty or one per vertex");
  if (!data.colors_rgb.empty() && data.colors_rgb.size() != n)
    return fail("colours must be empty or one per vertex");
  for (const auto& [name, values] : data.vertex_scalars) {
    if (values.size() != n) return fail("vertex property " + name + " must have one per vertex");
    if (name.empty() || name.find_first_of(" \t\n") != std::string::npos)
      return fail("bad vertex property name '" + name + "'");
  }
  for (const auto& t : data.triangles) {
    for (std::uint32_t v : t) {
      if (v >= n) return fail("triangle index " + std::to_string(v) + " out of range");
    }
  }
  if (!hostIsLittleEndian()) return fail("writing needs a little-endian host");
  std::ofstream out(path, std::ios::binary);
  if (!out) return fail("cannot open for writing");
  out << "ply\nformat binary_little_endian 1.0\n";
  for (const std::string& c : data.comments) {
    std::string line = c;
    for (char& ch : line) {
      if (ch == '\n' || ch == '\r') ch = ' ';
    }
    out << "comment " << line << "\n";
  }
  out << "element vertex " << n << "\nproperty float x\nproperty float y\nproperty float z\n";
  if (!data.normals.empty()) out << "property float nx\nproperty float ny\nproperty float nz\n";
  if (!data.colors_rgb.empty())
    out << "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  for (const auto& [name, values] : data.vertex_scalars) out << "property float " << name << "\n";
  if (!data.triangles.empty())
    out << "element face " << data.triangles.size() << "\nproperty list uchar int vertex_indices\n";
  out << "end_header\n";
  for (std::size_t i = 0; i < n; ++i) {
    putLe(out, data.positions[i].data(), 12);
    if (!data.normals.empty()) putLe(out, data.normals[i].data(), 12);
    if (!data.colors_rgb.empty()) putLe(out, data.colors_rgb[i].data(), 3);
    for (const auto& [name, values] : data.vertex_scalars) putLe(out, &values[i], 4);
  }
  for (const auto& t : data.triangles) {
    const std::uint8_t three = 3;
    putLe(out, &three, 1);
    for (std::uint32_t v : t) {
      const std::int32_t iv = static_cast<std::int32_t>(v);
      putLe(out, &iv, 4);
    }
  }
  out.flush();
  if (!out) return fail("error while writing");
  return true;
}

}  // namespace common
}  // namespace active_mvs
