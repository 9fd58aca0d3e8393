#include "active_mvs/common/ply.h"

#include <algorithm>
#include <cassert>
#include <cctype>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>

#include "active_mvs/common/atomic_file.h"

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

/// A PLY header: the body's format and elements, and where the body starts.
struct Header {
  Format format = Format::kAscii;
  bool has_format = false;
  bool ended = false;  ///< end_header seen
  std::vector<Element> elements;
  std::size_t lines = 0;       ///< header lines read, end_header included
  std::size_t body_start = 0;  ///< offset of the byte after end_header's line
};

// The rest of a `format` line: the body's encoding. Returns what is wrong, or "".
std::string readFormat(std::istringstream& s, Header* header) {
  std::string f, version;
  s >> f >> version;
  if (f == "ascii")
    header->format = Format::kAscii;
  else if (f == "binary_little_endian")
    header->format = Format::kBinaryLe;
  else if (f == "binary_big_endian")
    header->format = Format::kBinaryBe;
  else
    return "unknown format '" + f + "'";
  header->has_format = true;
  return "";
}

// The rest of an `element` line: 'NAME COUNT'. Returns what is wrong, or "".
std::string readElement(std::istringstream& s, Header* header) {
  Element e;
  long long count = -1;
  s >> e.name >> count;
  if (e.name.empty() || !s || count < 0) return "expected 'element NAME COUNT'";
  e.count = static_cast<std::uint64_t>(count);
  header->elements.push_back(e);
  return "";
}

// The rest of a `property` line, 'TYPE NAME' or 'list COUNT_TYPE INDEX_TYPE NAME', added to
// the last element. Returns what is wrong, or "".
std::string readProperty(std::istringstream& s, Header* header) {
  if (header->elements.empty()) return "a property before any element";
  Property p;
  std::string t;
  s >> t;
  if (t == "list") {
    std::string ct, it;
    s >> ct >> it >> p.name;
    p.is_list = true;
    if (!parseType(ct, &p.count_type) || !parseType(it, &p.type) || p.name.empty())
      return "expected 'property list COUNT_TYPE INDEX_TYPE NAME'";
  } else {
    s >> p.name;
    if (!parseType(t, &p.type) || p.name.empty())
      return "expected 'property TYPE NAME' with a PLY scalar type";
  }
  header->elements.back().properties.push_back(p);
  return "";
}

// A header line after the first ('\r' stripped), by its keyword. Returns what is wrong, or
// "".
std::string readHeaderLine(const std::string& line, Header* header,
                           std::vector<std::string>* comments) {
  std::istringstream s(line);
  std::string keyword;
  s >> keyword;
  if (keyword.empty()) return "";
  if (keyword == "format") return readFormat(s, header);
  if (keyword == "comment" || keyword == "obj_info") {
    const std::size_t at = line.find(keyword) + keyword.size();
    comments->push_back(at < line.size() ? line.substr(at + 1) : std::string());
    return "";
  }
  if (keyword == "element") return readElement(s, header);
  if (keyword == "property") return readProperty(s, header);
  if (keyword == "end_header") {
    header->ended = true;
    return "";
  }
  return "unknown keyword '" + keyword + "'";
}

// parsePly's first stage: the header, from 'ply' to end_header, its comments into
// *comments. False with *why (the line and what is wrong with it) for a malformed one.
bool readHeader(const std::string& bytes, Header* header, std::vector<std::string>* comments,
                std::string* why) {
  std::size_t pos = 0;
  while (pos < bytes.size() && !header->ended) {
    const std::size_t eol = bytes.find('\n', pos);
    if (eol == std::string::npos) break;
    std::string line = bytes.substr(pos, eol - pos);
    pos = eol + 1;
    ++header->lines;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::string what;
    if (header->lines == 1) {
      std::string magic;
      std::istringstream(line) >> magic;
      if (magic != "ply") what = "the first line must be 'ply'";
    } else {
      what = readHeaderLine(line, header, comments);
    }
    if (!what.empty()) {
      *why = "header line " + std::to_string(header->lines) + ": " + what + " ('" + line + "')";
      return false;
    }
  }
  if (!header->ended) {
    *why = "the header has no end_header line";
    return false;
  }
  if (!header->has_format) {
    *why = "the header has no format line";
    return false;
  }
  header->body_start = pos;
  return true;
}

// parsePly's second stage, before anything is allocated: every entry of an element takes
// at least a byte per property (binary: the sum of its fixed sizes; ascii: two characters a
// value), so a count the body cannot hold is refused. False with *why for such a count.
bool checkCounts(const Header& header, std::size_t body_bytes, std::string* why) {
  assert(header.ended && header.has_format);  // readHeader() first
  for (const Element& e : header.elements) {
    std::size_t min_bytes = 0;
    for (const Property& p : e.properties)
      min_bytes +=
          header.format == Format::kAscii ? 2 : typeSize(p.is_list ? p.count_type : p.type);
    if (min_bytes > 0 && e.count > body_bytes / min_bytes + 1) {
      std::ostringstream m;
      m << "element " << e.name << " declares " << e.count << " entries but only " << body_bytes
        << " bytes follow the header (truncated)";
      *why = m.str();
      return false;
    }
  }
  return true;
}

/// Where the properties that PlyData keeps sit among an element's (-1: absent).
struct ElementLayout {
  bool is_vertex = false;
  bool is_face = false;
  int x = -1, y = -1, z = -1, nx = -1, ny = -1, nz = -1, red = -1, green = -1, blue = -1;
  int vertex_indices = -1;       ///< face: the list of vertex indices
  std::vector<int> scalar_slot;  ///< per property: its PlyData::vertex_scalars index, or -1
  bool hasPosition() const { return x >= 0 && y >= 0 && z >= 0; }
  bool hasNormals() const { return nx >= 0 && ny >= 0 && nz >= 0; }
  bool hasColors() const { return red >= 0 && green >= 0 && blue >= 0; }
};

// Finds the known properties of element e; a vertex's other scalar properties get a slot in
// data->vertex_scalars.
ElementLayout layoutOf(const Element& e, PlyData* data) {
  ElementLayout l;
  l.is_vertex = e.name == "vertex";
  l.is_face = e.name == "face";
  l.scalar_slot.assign(e.properties.size(), -1);
  const std::pair<const char*, int ElementLayout::*> named[] = {
      {"x", &ElementLayout::x},         {"y", &ElementLayout::y},
      {"z", &ElementLayout::z},         {"nx", &ElementLayout::nx},
      {"ny", &ElementLayout::ny},       {"nz", &ElementLayout::nz},
      {"red", &ElementLayout::red},     {"r", &ElementLayout::red},
      {"green", &ElementLayout::green}, {"g", &ElementLayout::green},
      {"blue", &ElementLayout::blue},   {"b", &ElementLayout::blue}};
  for (std::size_t k = 0; k < e.properties.size(); ++k) {
    const Property& p = e.properties[k];
    const int ki = static_cast<int>(k);
    if (l.is_face && p.is_list && (p.name == "vertex_indices" || p.name == "vertex_index"))
      l.vertex_indices = ki;
    if (!l.is_vertex || p.is_list) continue;
    const auto* known = std::find_if(std::begin(named), std::end(named),
                                     [&](const auto& n) { return p.name == n.first; });
    if (known != std::end(named)) {
      l.*(known->second) = ki;
    } else {
      l.scalar_slot[k] = static_cast<int>(data->vertex_scalars.size());
      data->vertex_scalars.emplace_back(p.name, std::vector<float>());
    }
  }
  return l;
}

// A face's vertex index list as a fan of triangles. Returns what is wrong, or "".
std::string addFace(const std::vector<double>& list, PlyData* data) {
  if (list.size() < 3) return "a face with fewer than 3 vertices";
  for (double v : list) {
    if (!(v >= 0.0) || v != std::floor(v) || v >= static_cast<double>(data->positions.size()))
      return "vertex index " + std::to_string(static_cast<long long>(v)) + " out of range (" +
             std::to_string(data->positions.size()) + " vertices)";
  }
  for (std::size_t t = 1; t + 1 < list.size(); ++t) {
    data->triangles.push_back({static_cast<std::uint32_t>(list[0]),
                               static_cast<std::uint32_t>(list[t]),
                               static_cast<std::uint32_t>(list[t + 1])});
  }
  return "";
}

// A vertex from its property values: position, and normal, colour and scalars where the
// layout has them. Returns what is wrong, or "".
std::string addVertex(const ElementLayout& l, const std::vector<double>& values, PlyData* data) {
  assert(l.is_vertex && l.hasPosition() && values.size() == l.scalar_slot.size());
  const Eigen::Vector3f p(static_cast<float>(values[l.x]), static_cast<float>(values[l.y]),
                          static_cast<float>(values[l.z]));
  if (!p.allFinite()) return "non-finite position";
  data->positions.push_back(p);
  if (l.hasNormals())
    data->normals.emplace_back(static_cast<float>(values[l.nx]), static_cast<float>(values[l.ny]),
                               static_cast<float>(values[l.nz]));
  if (l.hasColors()) {
    auto c = [](double v) {
      return static_cast<std::uint8_t>(std::min(255.0, std::max(0.0, std::round(v))));
    };
    data->colors_rgb.push_back({c(values[l.red]), c(values[l.green]), c(values[l.blue])});
  }
  for (std::size_t k = 0; k < values.size(); ++k) {
    if (l.scalar_slot[k] >= 0)
      data->vertex_scalars[l.scalar_slot[k]].second.push_back(static_cast<float>(values[k]));
  }
  return "";
}

// One entry of element e: its scalar properties into *values (one per property), its lists
// read, a face's vertex indices added as triangles, a vertex added. Returns what is wrong,
// or "".
std::string readEntry(const Element& e, const ElementLayout& l, BodyReader* in,
                      std::vector<double>* values, std::vector<double>* list, PlyData* data) {
  assert(values->size() == e.properties.size() && l.scalar_slot.size() == e.properties.size());
  for (std::size_t k = 0; k < e.properties.size(); ++k) {
    const Property& p = e.properties[k];
    if (!p.is_list) {
      if (!in->read(p.type, &(*values)[k]))
        return "cannot read property " + p.name + " (truncated or not a number)";
      continue;
    }
    double n = 0.0;
    if (!in->read(p.count_type, &n) || !(n >= 0.0) || n != std::floor(n) || n > 1e6)
      return "bad list length of property " + p.name;
    list->resize(static_cast<std::size_t>(n));
    for (double& v : *list) {
      if (!in->read(p.type, &v)) return "cannot read list " + p.name + " (truncated)";
    }
    if (static_cast<int>(k) == l.vertex_indices) {
      const std::string what = addFace(*list, data);
      if (!what.empty()) return what;
    }
  }
  return l.is_vertex ? addVertex(l, *values, data) : "";
}

// parsePly's third stage, once per element in file order: its entries from the body into
// *data. False with *why (the entry, its line in ascii, what is wrong) for bad data.
bool readEntries(const Element& e, Format format, BodyReader* in, PlyData* data, std::string* why) {
  const ElementLayout l = layoutOf(e, data);
  if (l.is_vertex) {
    if (!l.hasPosition()) {
      *why = "element vertex has no x, y and z properties";
      return false;
    }
    data->positions.reserve(e.count);
    if (l.hasNormals()) data->normals.reserve(e.count);
    if (l.hasColors()) data->colors_rgb.reserve(e.count);
    for (auto& [n, v] : data->vertex_scalars) v.reserve(e.count);
  }
  std::vector<double> values(e.properties.size(), 0.0);
  std::vector<double> list;
  for (std::uint64_t i = 0; i < e.count; ++i) {
    const std::string what = readEntry(e, l, in, &values, &list, data);
    if (what.empty()) continue;
    std::ostringstream m;
    m << "element " << e.name << " " << i;
    if (format == Format::kAscii) m << " (line " << in->line() << ")";
    m << ": " << what;
    *why = m.str();
    return false;
  }
  if (l.is_face && l.vertex_indices < 0 && e.count > 0) {
    *why = "element face has no vertex_indices list";
    return false;
  }
  return true;
}

}  // namespace

const std::vector<float>* PlyData::scalar(const std::string& name) const {
  for (const auto& [n, values] : vertex_scalars) {
    if (n == name) return &values;
  }
  return nullptr;
}

bool parsePly(const std::string& bytes, const std::string& name, PlyData* data, std::string* why) {
  auto fail = [&](const std::string& what) {
    if (why != nullptr) *why = name + ": " + what;
    return false;
  };
  *data = PlyData();
  Header header;
  std::string what;
  if (!readHeader(bytes, &header, &data->comments, &what)) return fail(what);
  if (!checkCounts(header, bytes.size() - header.body_start, &what)) return fail(what);
  BodyReader in(bytes, header.body_start, header.format);
  in.setLine(header.lines + 1);
  bool have_vertices = false;
  for (const Element& e : header.elements) {
    if (!readEntries(e, header.format, &in, data, &what)) return fail(what);
    have_vertices = have_vertices || e.name == "vertex";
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

namespace {

// The binary PLY of data (checked by writePly) into out.
bool writePlyBody(const PlyData& data, std::ostream& out) {
  const std::size_t n = data.positions.size();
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
  return static_cast<bool>(out);
}

}  // namespace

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
  return writeFileAtomically(
      path, [&data](std::ostream& out, std::string*) { return writePlyBody(data, out); }, why);
}

}  // namespace common
}  // namespace active_mvs
