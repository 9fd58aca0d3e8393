#include "active_mvs/surfel/ply_io.h"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>

namespace active_mvs {
namespace surfel {

namespace {

constexpr std::size_t kRecordBytes = 6 * 4 + 3 + 2 * 4;

void packRecord(const Surfel& s, char* out) {
  float f[6] = {s.p_W.x(), s.p_W.y(), s.p_W.z(), s.n_W.x(), s.n_W.y(), s.n_W.z()};
  std::memcpy(out, f, sizeof(f));
  out += sizeof(f);
  for (int c = 0; c < 3; ++c) *out++ = static_cast<char>(s.rgb[c]);
  const float rw[2] = {s.radius_m, s.weight};
  std::memcpy(out, rw, sizeof(rw));
}

template <typename ForEach>
bool writeImpl(const std::string& path, std::size_t count, const ForEach& for_each,
               std::string* why) {
  static_assert(sizeof(float) == 4, "PLY float is 4 bytes");
  const std::uint16_t probe = 1;
  if (*reinterpret_cast<const std::uint8_t*>(&probe) != 1) {
    *why = "writePly supports little-endian hosts only";
    return false;
  }
  const std::string tmp = path + ".tmp";
  std::FILE* f = std::fopen(tmp.c_str(), "wb");
  if (f == nullptr) {
    *why = "cannot open '" + tmp + "' for writing: " + std::strerror(errno);
    return false;
  }
  std::ostringstream header;
  header << "ply\nformat binary_little_endian 1.0\ncomment active_mvs surfel model (world "
            "frame, metres)\nelement vertex "
         << count
         << "\nproperty float x\nproperty float y\nproperty float z\nproperty float nx\n"
            "property float ny\nproperty float nz\nproperty uchar red\nproperty uchar green\n"
            "property uchar blue\nproperty float radius\nproperty float weight\nend_header\n";
  const std::string h = header.str();
  bool ok = std::fwrite(h.data(), 1, h.size(), f) == h.size();
  std::vector<char> buf;
  buf.reserve(kRecordBytes * 4096);
  char rec[kRecordBytes];
  std::size_t written = 0;
  for_each([&](const Surfel& s) {
    packRecord(s, rec);
    buf.insert(buf.end(), rec, rec + kRecordBytes);
    ++written;
    if (buf.size() >= kRecordBytes * 4096) {
      ok = ok && std::fwrite(buf.data(), 1, buf.size(), f) == buf.size();
      buf.clear();
    }
  });
  if (!buf.empty()) ok = ok && std::fwrite(buf.data(), 1, buf.size(), f) == buf.size();
  const int err = errno;
  if (std::fclose(f) != 0) ok = false;
  if (!ok || written != count) {
    *why = "writing '" + tmp + "' failed: " + std::strerror(err);
    std::remove(tmp.c_str());
    return false;
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    *why = "cannot rename '" + tmp + "' to '" + path + "': " + std::strerror(errno);
    std::remove(tmp.c_str());
    return false;
  }
  return true;
}

int typeSize(const std::string& t) {
  if (t == "char" || t == "uchar" || t == "int8" || t == "uint8") return 1;
  if (t == "short" || t == "ushort" || t == "int16" || t == "uint16") return 2;
  if (t == "int" || t == "uint" || t == "float" || t == "int32" || t == "uint32" || t == "float32")
    return 4;
  if (t == "double" || t == "float64") return 8;
  return 0;
}

double readBinary(const char* p, const std::string& t) {
  auto get = [p](auto v) {
    std::memcpy(&v, p, sizeof(v));
    return static_cast<double>(v);
  };
  if (t == "char" || t == "int8") return get(std::int8_t{});
  if (t == "uchar" || t == "uint8") return get(std::uint8_t{});
  if (t == "short" || t == "int16") return get(std::int16_t{});
  if (t == "ushort" || t == "uint16") return get(std::uint16_t{});
  if (t == "int" || t == "int32") return get(std::int32_t{});
  if (t == "uint" || t == "uint32") return get(std::uint32_t{});
  if (t == "float" || t == "float32") return get(float{});
  return get(double{});
}

void assign(Surfel* s, const std::string& name, double v) {
  if (name == "x")
    s->p_W.x() = v;
  else if (name == "y")
    s->p_W.y() = v;
  else if (name == "z")
    s->p_W.z() = v;
  else if (name == "nx")
    s->n_W.x() = v;
  else if (name == "ny")
    s->n_W.y() = v;
  else if (name == "nz")
    s->n_W.z() = v;
  else if (name == "red")
    s->rgb[0] = static_cast<std::uint8_t>(v);
  else if (name == "green")
    s->rgb[1] = static_cast<std::uint8_t>(v);
  else if (name == "blue")
    s->rgb[2] = static_cast<std::uint8_t>(v);
  else if (name == "radius")
    s->radius_m = v;
  else if (name == "weight")
    s->weight = v;
}

}  // namespace

bool writePly(const std::string& path, const SurfelMap& map, std::string* why) {
  return writeImpl(
      path, map.size(), [&map](const auto& f) { map.forEach(f); }, why);
}

bool writePly(const std::string& path, const std::vector<Surfel>& surfels, std::string* why) {
  return writeImpl(
      path, surfels.size(),
      [&surfels](const auto& f) {
        for (const Surfel& s : surfels) f(s);
      },
      why);
}

bool readPly(const std::string& path, std::vector<Surfel>* surfels, std::string* why) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    *why = "cannot open '" + path + "': " + std::strerror(errno);
    return false;
  }
  std::string line;
  if (!std::getline(in, line) || line != "ply") {
    *why = "'" + path + "' is not a PLY file";
    return false;
  }
  std::string format;
  std::size_t count = 0;
  bool in_vertex = false, seen_vertex = false;
  std::vector<std::pair<std::string, std::string>> props;  // (type, name) of vertex
  while (std::getline(in, line)) {
    std::istringstream ls(line);
    std::string word;
    ls >> word;
    if (word == "format") {
      ls >> format;
    } else if (word == "element") {
      std::string name;
      std::size_t n = 0;
      ls >> name >> n;
      if (seen_vertex && !in_vertex) continue;
      in_vertex = name == "vertex";
      if (in_vertex) {
        seen_vertex = true;
        count = n;
      } else if (!seen_vertex && n > 0) {
        *why = "element '" + name + "' before vertex is not supported";
        return false;
      }
    } else if (word == "property" && in_vertex) {
      std::string type, name;
      ls >> type >> name;
      if (type == "list" || typeSize(type) == 0) {
        *why = "unsupported vertex property type '" + type + "'";
        return false;
      }
      props.emplace_back(type, name);
    } else if (word == "end_header") {
      break;
    }
  }
  if (line != "end_header" || !seen_vertex) {
    *why = "'" + path + "' has no end_header or no vertex element";
    return false;
  }
  if (format != "binary_little_endian" && format != "ascii") {
    *why = "unsupported PLY format '" + format + "'";
    return false;
  }
  surfels->clear();
  surfels->reserve(count);
  std::size_t record = 0;
  for (const auto& p : props) record += typeSize(p.first);
  std::vector<char> buf(record);
  for (std::size_t i = 0; i < count; ++i) {
    Surfel s;
    if (format == "ascii") {
      for (const auto& p : props) {
        double v;
        if (!(in >> v)) {
          *why = "'" + path + "' ends after " + std::to_string(i) + " of " + std::to_string(count) +
                 " vertices";
          return false;
        }
        assign(&s, p.second, v);
      }
    } else {
      if (!in.read(buf.data(), record)) {
        *why = "'" + path + "' ends after " + std::to_string(i) + " of " + std::to_string(count) +
               " vertices";
        return false;
      }
      const char* q = buf.data();
      for (const auto& p : props) {
        assign(&s, p.second, readBinary(q, p.first));
        q += typeSize(p.first);
      }
    }
    surfels->push_back(s);
  }
  return true;
}

}  // namespace surfel
}  // namespace active_mvs
