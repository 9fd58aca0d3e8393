// Mesh files through assimp: every aiMesh becomes one Mesh in world coordinates with its
// material's diffuse colour and diffuse texture (read with OpenCV, or decoded from an
// embedded texture).
#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <set>
#include <sstream>
#include <vector>

#include <sys/stat.h>

#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <assimp/Importer.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "active_mvs/sim/scene.h"
#include "scene_internal.h"

namespace active_mvs {
namespace sim {
namespace internal {

/// Decodes an uncompressed or RLE-compressed true-colour / grey TGA (image types 2, 3, 10,
/// 11; 8, 24 or 32 bits per pixel), which OpenCV cannot read but COLLADA models often use.
/// Returns an empty Mat for anything else or a truncated file.
cv::Mat decodeTga(const std::vector<unsigned char>& b) {
  if (b.size() < 18) return cv::Mat();
  const int id_len = b[0];
  const int cmap_type = b[1];
  const int type = b[2];
  const int cmap_len = b[5] | (b[6] << 8);
  const int cmap_bits = b[7];
  const int w = b[12] | (b[13] << 8);
  const int h = b[14] | (b[15] << 8);
  const int bpp = b[16];
  const bool top_down = (b[17] & 0x20) != 0;
  const bool rle = type == 10 || type == 11;
  const bool grey = type == 3 || type == 11;
  if (!(type == 2 || type == 3 || type == 10 || type == 11) || w <= 0 || h <= 0 || w > 16384 ||
      h > 16384 || !(grey ? bpp == 8 : (bpp == 24 || bpp == 32))) {
    return cv::Mat();
  }
  const std::size_t px = bpp / 8;
  std::size_t pos = 18 + id_len + (cmap_type != 0 ? cmap_len * ((cmap_bits + 7) / 8) : 0);
  const std::size_t total = static_cast<std::size_t>(w) * h;
  std::vector<unsigned char> raw(total * px);
  std::size_t filled = 0;
  while (filled < total) {
    std::size_t count = total - filled;
    bool repeat = false;
    if (rle) {
      if (pos >= b.size()) return cv::Mat();
      const unsigned char header = b[pos++];
      count = std::min<std::size_t>((header & 0x7f) + 1, total - filled);
      repeat = (header & 0x80) != 0;
    }
    const std::size_t need = repeat ? px : count * px;
    if (pos + need > b.size()) return cv::Mat();
    for (std::size_t i = 0; i < count; ++i) {
      const unsigned char* src = &b[pos + (repeat ? 0 : i * px)];
      std::copy(src, src + px, &raw[(filled + i) * px]);
    }
    pos += need;
    filled += count;
  }
  cv::Mat img(h, w, grey ? CV_8UC1 : (bpp == 32 ? CV_8UC4 : CV_8UC3), raw.data());
  cv::Mat bgr;
  if (grey) {
    cv::cvtColor(img, bgr, cv::COLOR_GRAY2BGR);
  } else if (bpp == 32) {
    cv::cvtColor(img, bgr, cv::COLOR_BGRA2BGR);  // TGA stores B, G, R(, A)
  } else {
    bgr = img.clone();
  }
  if (!top_down) cv::flip(bgr, bgr, 0);
  return bgr;
}

}  // namespace internal

namespace {

using internal::MeshFileImport;

constexpr unsigned kImportFlags = aiProcess_Triangulate | aiProcess_JoinIdenticalVertices |
                                  aiProcess_GenSmoothNormals | aiProcess_FlipUVs |
                                  aiProcess_SortByPType | aiProcess_ValidateDataStructure |
                                  aiProcess_FindInvalidData | aiProcess_PreTransformVertices;

/// Import in two stages: read and validate only, check what assimp's post-processing steps
/// assume but its validation does not (faces with no indices abort the process in
/// TriangulateProcess: found by fuzzing), then run the other steps.
constexpr unsigned kReadFlags = aiProcess_ValidateDataStructure;

const aiScene* postProcess(Assimp::Importer* importer, const aiScene* ai, std::string* why) {
  if (ai == nullptr) {
    *why = importer->GetErrorString();
    return nullptr;
  }
  for (unsigned m = 0; m < ai->mNumMeshes; ++m) {
    const aiMesh* am = ai->mMeshes[m];
    if (am == nullptr) continue;
    for (unsigned f = 0; f < am->mNumFaces; ++f) {
      const aiFace& face = am->mFaces[f];
      if (face.mNumIndices == 0 || face.mIndices == nullptr) {
        *why = "mesh " + std::to_string(m) + " face " + std::to_string(f) + " has no vertices";
        return nullptr;
      }
      for (unsigned k = 0; k < face.mNumIndices; ++k) {
        if (face.mIndices[k] >= am->mNumVertices) {
          *why = "mesh " + std::to_string(m) + " face " + std::to_string(f) +
                 " refers to a vertex out of range";
          return nullptr;
        }
      }
    }
  }
  const aiScene* done = importer->ApplyPostProcessing(kImportFlags & ~kReadFlags);
  if (done == nullptr) *why = importer->GetErrorString();
  return done;
}

/// Caps the work a hostile file can cause.
constexpr std::size_t kMaxVertices = 20u * 1000u * 1000u;

/// Assimp trusts the element counts of a PLY header and reserves memory for them before
/// reading: a 60-byte file claiming 1e11 vertices stalls it for a minute. Rejects headers
/// whose element counts cannot fit in the bytes that follow (at least one byte each).
bool plyHeaderPlausible(const char* data, std::size_t size, std::string* why) {
  // Assimp recognises a PLY by the token "ply" (after any white space), whatever follows it.
  std::size_t start = 0;
  while (start < size && std::isspace(static_cast<unsigned char>(data[start]))) ++start;
  if (size - start < 3 || std::string(data + start, 3) != "ply") return true;  // not a PLY
  if (size - start < 4 || (data[start + 3] != '\n' && data[start + 3] != '\r')) {
    *why = "PLY: the first line must be 'ply'";
    return false;
  }
  const std::size_t limit = std::min<std::size_t>(size - start, 1 << 16);
  const std::string head(data + start, limit);
  // "end_header" must be a line of its own followed by a line break: assimp loops forever
  // on a header whose end_header is inside a line at the end of the buffer (fuzzing).
  std::size_t end = std::string::npos;
  for (std::size_t pos = head.find("\nend_header"); pos != std::string::npos;
       pos = head.find("\nend_header", pos + 1)) {
    const std::size_t after = pos + 11;
    if (after < head.size() && (head[after] == '\n' || head[after] == '\r')) {
      end = pos + 1;
      break;
    }
  }
  if (end == std::string::npos) {
    *why = "PLY header has no 'end_header' line in its first 64 KiB";
    return false;
  }
  const std::size_t body = size - start - std::min(size - start, end + 11);
  // Assimp 5.2's PLY header parser can loop forever on a malformed header line (found by
  // fuzzing): accept only the header grammar of the PLY specification.
  static const std::set<std::string> kTypes = {
      "char", "uchar", "short", "ushort", "int",   "uint",   "float",   "double",
      "int8", "uint8", "int16", "uint16", "int32", "uint32", "float32", "float64"};
  std::istringstream lines(head.substr(0, end));
  std::string line;
  double total = 0.0;
  int line_no = 0;
  while (std::getline(lines, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    auto bad = [&](const std::string& what) {
      *why = "PLY header line " + std::to_string(line_no) + ": " + what;
      return false;
    };
    for (char c : line) {
      if (static_cast<unsigned char>(c) < 0x20 || static_cast<unsigned char>(c) > 0x7e) {
        if (c != '\t') return bad("non-printable character");
      }
    }
    std::istringstream words(line);
    std::string keyword;
    if (!(words >> keyword)) continue;
    if (line_no == 1) {
      if (keyword != "ply") return bad("expected 'ply'");
      continue;
    }
    if (keyword == "comment" || keyword == "obj_info") continue;
    if (keyword == "format") {
      std::string fmt, version;
      if (!(words >> fmt >> version) ||
          (fmt != "ascii" && fmt != "binary_little_endian" && fmt != "binary_big_endian")) {
        return bad("bad format line");
      }
    } else if (keyword == "element") {
      std::string name, count_text;
      if (!(words >> name >> count_text) ||
          count_text.find_first_not_of("0123456789") != std::string::npos ||
          count_text.size() > 12) {
        return bad("bad element line");
      }
      total += std::stod(count_text);
    } else if (keyword == "property") {
      std::string type, name;
      if (!(words >> type)) return bad("bad property line");
      if (type == "list") {
        std::string count_type, item_type;
        if (!(words >> count_type >> item_type >> name) || kTypes.count(count_type) == 0 ||
            kTypes.count(item_type) == 0) {
          return bad("bad property list line");
        }
      } else if (kTypes.count(type) == 0 || !(words >> name)) {
        return bad("bad property line");
      }
    }
    // Other printable lines: old exporters (Blender 2.4) wrote comments without "comment";
    // assimp skips them, and so do we.
  }
  if (!(total > 0.0)) {
    *why = "PLY header declares no elements";
    return false;
  }
  if (total > static_cast<double>(body)) {
    std::ostringstream s;
    s << "PLY header declares " << total << " elements but only " << body << " bytes follow";
    *why = s.str();
    return false;
  }
  return true;
}

/// Whether the bytes look like a COLLADA document: assimp's test, the token "<collada" in
/// any case (it looks in the first 200 bytes, we in the first 64 KiB).
bool looksLikeCollada(const char* data, std::size_t size) {
  std::string head;  // lower case, without the NUL bytes of UTF-16 or UTF-32 (as assimp does)
  for (std::size_t i = 0; i < std::min<std::size_t>(size, 1 << 16); ++i) {
    if (data[i] != '\0') head.push_back(std::tolower(static_cast<unsigned char>(data[i])));
  }
  return head.find("<collada") != std::string::npos;
}

bool hasExtension(const std::string& name, const std::string& ext) {
  if (name.size() < ext.size()) return false;
  for (std::size_t i = 0; i < ext.size(); ++i) {
    const char c = name[name.size() - ext.size() + i];
    if (std::tolower(static_cast<unsigned char>(c)) != ext[i]) return false;
  }
  return true;
}

/// Assimp's COLLADA parser (5.2) trusts the counts a document declares and reserves memory
/// for them before it reads the values (<float_array count>, <triangles count> times the
/// number of index offsets, the sum of a <vcount>), and it reads a <p> index list until the
/// end of the text, taking a character it cannot parse for a 0 without moving past it: one
/// stray ']' in a <p> made it grow an index array to 2.4 GB (found by the fuzz target).
/// Before assimp sees a COLLADA document we scan its tags and reject
///   - a declared count (arrays, <accessor> count x stride, primitives, <vertex_weights>, the
///     indices of a primitive, the sum of a <vcount>) larger than the document's size: every
///     value takes at least one byte;
///   - count, stride and offset attributes that are not decimal numbers;
///   - <p>, <vcount> and <v> lists holding anything but digits, signs and white space;
///   - tags the scan cannot read (assimp's XML parser would refuse them too; so are UTF-16
///     documents, which assimp 5.2 calls malformed XML).
/// The scan does not expand XML entities: an '&' in an index list is rejected.
bool colladaPlausible(const char* data, std::size_t size, std::string* why) {
  const std::string doc(data, size);
  const double bytes = static_cast<double>(size);
  std::size_t pos = 0;
  auto lineAt = [&](std::size_t at) {
    return 1 + std::count(doc.begin(), doc.begin() + std::min(at, doc.size()), '\n');
  };
  auto fail = [&](std::size_t at, const std::string& what) {
    *why = "COLLADA line " + std::to_string(lineAt(at)) + ": " + what;
    return false;
  };
  auto isSpace = [](char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n'; };
  // Text from the document as the messages show it: at most 32 characters, printable.
  auto shown = [](const std::string& text) {
    std::string out = text.substr(0, 32);
    for (char& c : out) {
      if (!std::isprint(static_cast<unsigned char>(c))) c = '?';
    }
    return out + (text.size() > 32 ? "..." : "");
  };
  const std::size_t nul = doc.find('\0');
  if (nul != std::string::npos) {
    return fail(nul, "a NUL byte, which XML text cannot hold (UTF-16 and UTF-32 are not read)");
  }
  auto numberText = [](double v) {
    std::ostringstream s;
    s.precision(15);
    s << v;
    return s.str();
  };
  auto tooMany = [&](double declared, const std::string& what) {
    return what + " declares " + numberText(declared) + " values but the document has only " +
           std::to_string(size) + " bytes";
  };
  // The tag as the messages name it: <name count="..." ...> with its numeric attributes.
  auto tagText = [&](const std::string& name,
                     const std::vector<std::pair<std::string, std::string>>& attrs) {
    std::string text = "<" + shown(name);
    for (const auto& [k, v] : attrs) {
      if (k == "count" || k == "stride" || k == "offset") text += " " + k + "=\"" + shown(v) + "\"";
    }
    return text + ">";
  };
  // The primitive (<triangles>, <polylist>, ...) being read, if any.
  std::string prim;
  std::size_t prim_at = 0;
  double prim_count = 0.0;
  double prim_vcount_sum = 0.0;
  double prim_max_offset = 0.0;
  static const std::set<std::string> kPrimitives = {
      "lines", "linestrips", "polygons", "polylist", "triangles", "trifans", "tristrips"};
  auto primitiveIndices = [&]() {
    double per = 0.0;  // polygons, strips and fans do not declare their index count
    if (prim == "triangles") per = 3.0 * prim_count;
    if (prim == "lines") per = 2.0 * prim_count;
    if (prim == "polylist") per = prim_vcount_sum;
    return per * (prim_max_offset + 1.0);
  };
  auto endPrimitive = [&]() {
    const double indices = primitiveIndices();
    if (indices > bytes) {
      return fail(prim_at, tooMany(indices, "<" + prim + " count=\"" + numberText(prim_count) +
                                                "\"> (its <p> indices, " +
                                                numberText(prim_max_offset + 1) + " per vertex)"));
    }
    prim.clear();
    return true;
  };
  while ((pos = doc.find('<', pos)) != std::string::npos) {
    const std::size_t tag_at = pos;
    auto skipTo = [&](const char* end_mark, const char* what) {
      const std::size_t end = doc.find(end_mark, pos);
      if (end == std::string::npos) return fail(tag_at, std::string("unterminated ") + what);
      pos = end + std::strlen(end_mark);
      return true;
    };
    if (doc.compare(pos, 4, "<!--") == 0) {
      if (!skipTo("-->", "comment")) return false;
      continue;
    }
    if (doc.compare(pos, 9, "<![CDATA[") == 0) {
      if (!skipTo("]]>", "CDATA section")) return false;
      continue;
    }
    if (doc.compare(pos, 2, "<?") == 0) {
      if (!skipTo("?>", "processing instruction")) return false;
      continue;
    }
    if (doc.compare(pos, 2, "<!") == 0) {  // DOCTYPE and its declarations
      if (!skipTo(">", "declaration")) return false;
      continue;
    }
    const bool closing = doc.compare(pos, 2, "</") == 0;
    pos += closing ? 2 : 1;
    const std::size_t name_at = pos;
    while (pos < size && !isSpace(doc[pos]) && doc[pos] != '>' && doc[pos] != '/') ++pos;
    const std::string name = doc.substr(name_at, pos - name_at);
    if (name.empty()) return fail(tag_at, "unreadable tag");
    // Attributes: name="value" or name='value'.
    std::vector<std::pair<std::string, std::string>> attrs;
    bool self_closing = false;
    while (true) {
      while (pos < size && isSpace(doc[pos])) ++pos;
      if (pos >= size) return fail(tag_at, "unterminated tag <" + shown(name) + ">");
      if (doc[pos] == '>') break;
      if (doc[pos] == '/' && !closing && pos + 1 < size && doc[pos + 1] == '>') {
        self_closing = true;
        ++pos;
        break;
      }
      const std::size_t attr_at = pos;
      while (pos < size && !isSpace(doc[pos]) && doc[pos] != '=' && doc[pos] != '>' &&
             doc[pos] != '/') {
        ++pos;
      }
      const std::string attr = doc.substr(attr_at, pos - attr_at);
      while (pos < size && isSpace(doc[pos])) ++pos;
      if (closing || attr.empty() || pos >= size || doc[pos] != '=') {
        return fail(tag_at, "unreadable tag <" + shown(name) + ">");
      }
      ++pos;
      while (pos < size && isSpace(doc[pos])) ++pos;
      if (pos >= size || (doc[pos] != '"' && doc[pos] != '\'')) {
        return fail(tag_at, "unreadable tag <" + shown(name) + ">");
      }
      const std::size_t value_end = doc.find(doc[pos], pos + 1);
      if (value_end == std::string::npos)
        return fail(tag_at, "unterminated tag <" + shown(name) + ">");
      attrs.emplace_back(attr, doc.substr(pos + 1, value_end - pos - 1));
      pos = value_end + 1;
    }
    ++pos;  // past '>'
    if (closing) {
      if (!prim.empty() && name == prim && !endPrimitive()) return false;
      continue;
    }
    // A numeric attribute of this tag: false if it is there but not a decimal number.
    bool bad_number = false;
    auto number = [&](const char* key, double fallback) {
      double value = fallback;
      for (const auto& [k, v] : attrs) {
        if (k != key) continue;
        const std::size_t b = v.find_first_not_of(" \t\r\n");
        const std::size_t e = v.find_last_not_of(" \t\r\n");
        const std::string digits = b == std::string::npos ? "" : v.substr(b, e - b + 1);
        if (digits.empty() || digits.find_first_not_of("0123456789") != std::string::npos) {
          *why = "COLLADA line " + std::to_string(lineAt(tag_at)) + ": <" + shown(name) + " " + k +
                 "=\"" + shown(v) + "\">: not a decimal number";
          bad_number = true;
          return 0.0;
        }
        // More digits than a double holds exactly: far more than any document's size.
        value = digits.size() > 15 ? HUGE_VAL : std::stod(digits);
      }
      return value;
    };
    const bool is_array = name.size() > 6 && name.compare(name.size() - 6, 6, "_array") == 0;
    if (is_array || kPrimitives.count(name) > 0 || name == "vertex_weights") {
      const double count = number("count", 0.0);
      if (bad_number) return false;
      if (count > bytes) return fail(tag_at, tooMany(count, tagText(name, attrs)));
      if (kPrimitives.count(name) > 0 && !self_closing) {
        if (!prim.empty() && !endPrimitive()) return false;
        prim = name;
        prim_at = tag_at;
        prim_count = count;
        prim_vcount_sum = 0.0;
        prim_max_offset = 0.0;
      }
    } else if (name == "accessor") {
      const double count = number("count", 0.0);
      const double stride = number("stride", 1.0);
      const double offset = number("offset", 0.0);
      if (bad_number) return false;
      if (count > bytes || stride > bytes || offset > bytes || offset + count * stride > bytes) {
        return fail(tag_at, tooMany(offset + count * stride, tagText(name, attrs)));
      }
    } else if (name == "input") {
      const double offset = number("offset", 0.0);
      if (bad_number) return false;
      if (offset > bytes) {
        return fail(tag_at, tagText(name, attrs) + ": the offset is larger than the document's " +
                                std::to_string(size) + " bytes");
      }
      if (!prim.empty()) prim_max_offset = std::max(prim_max_offset, offset);
    } else if ((name == "p" || name == "vcount" || name == "v") && !self_closing) {
      // An index list: integers and white space up to its end tag, nothing else.
      const std::size_t end = doc.find('<', pos);
      const std::string end_tag = "</" + name;
      if (end == std::string::npos || doc.compare(end, end_tag.size(), end_tag) != 0 ||
          (end + end_tag.size() < size && !isSpace(doc[end + end_tag.size()]) &&
           doc[end + end_tag.size()] != '>')) {
        return fail(tag_at,
                    "<" + name + "> holds something other than numbers before </" + name + ">");
      }
      double sum = 0.0;
      double value = -1.0;  // the number being read, -1 between numbers
      for (std::size_t i = pos; i < end; ++i) {
        const char c = doc[i];
        if (c >= '0' && c <= '9') {
          value = (value < 0.0 ? 0.0 : value * 10.0) + (c - '0');
          continue;
        }
        if (value >= 0.0) sum += value;
        value = -1.0;
        if (!isSpace(c) && c != '-' && c != '+') {
          std::ostringstream what;
          what << "<" << name << "> ("
               << (prim.empty() ? std::string("index list") : "in <" + prim + ">") << "): ";
          if (std::isprint(static_cast<unsigned char>(c))) {
            what << "'" << c << "'";
          } else {
            what << "byte 0x" << std::hex << static_cast<int>(static_cast<unsigned char>(c));
          }
          what << " is not part of a number (only digits, signs and white space)";
          return fail(i, what.str());
        }
      }
      if (value >= 0.0) sum += value;
      if (name == "vcount") {
        if (sum > bytes) return fail(tag_at, tooMany(sum, "<vcount> (its sum)"));
        if (!prim.empty()) prim_vcount_sum += sum;
      }
      pos = end;
    }
  }
  if (!prim.empty() && !endPrimitive()) return false;
  return true;
}

/// A readable regular file (not a directory, device or FIFO that could block a reader).
bool fileExists(const std::string& path) {
  struct stat st;
  return stat(path.c_str(), &st) == 0 && S_ISREG(st.st_mode) && std::ifstream(path).good();
}

/// Reads an image file with OpenCV, or with decodeTga for .tga files.
cv::Mat readImage(const std::string& path) {
  std::string ext = path.size() > 4 ? path.substr(path.size() - 4) : "";
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return std::tolower(c); });
  if (ext != ".tga") return cv::imread(path, cv::IMREAD_COLOR);
  std::ifstream in(path, std::ios::binary);
  std::vector<unsigned char> bytes((std::istreambuf_iterator<char>(in)),
                                   std::istreambuf_iterator<char>());
  return internal::decodeTga(bytes);
}

std::string dirOf(const std::string& path) {
  const std::size_t slash = path.find_last_of('/');
  return slash == std::string::npos ? std::string(".") : path.substr(0, slash);
}

/// Loads the diffuse texture of a material into the scene; returns its index, -1 if the
/// material has none, -2 on error (message in *why).
int loadMaterialTexture(const aiScene* ai, const aiMaterial* mat, const std::string& base_dir,
                        const std::vector<std::string>& texture_dirs, const std::string& source,
                        Scene* scene, std::string* why) {
  if (mat->GetTextureCount(aiTextureType_DIFFUSE) == 0) return -1;
  aiString tex_path;
  if (mat->GetTexture(aiTextureType_DIFFUSE, 0, &tex_path) != AI_SUCCESS) return -1;
  std::string name(tex_path.C_Str());
  aiString mat_name;
  const std::string material =
      "material '" +
      std::string(mat->Get(AI_MATKEY_NAME, mat_name) == AI_SUCCESS ? mat_name.C_Str() : "") + "'";
  cv::Mat bgr;
  if (!name.empty() && name[0] == '*') {
    // Embedded texture "*N".
    char* end = nullptr;
    const long idx = std::strtol(name.c_str() + 1, &end, 10);
    if (end == name.c_str() + 1 || idx < 0 || idx >= static_cast<long>(ai->mNumTextures)) {
      *why = source + ": " + material + " texture '" + name + "': no such embedded texture";
      return -2;
    }
    const aiTexture* t = ai->mTextures[idx];
    if (t->mHeight == 0) {
      cv::Mat raw(1, static_cast<int>(t->mWidth), CV_8UC1, reinterpret_cast<void*>(t->pcData));
      bgr = cv::imdecode(raw, cv::IMREAD_COLOR);
    } else {
      cv::Mat bgra(static_cast<int>(t->mHeight), static_cast<int>(t->mWidth), CV_8UC4,
                   reinterpret_cast<void*>(t->pcData));  // aiTexel is b, g, r, a
      cv::cvtColor(bgra, bgr, cv::COLOR_BGRA2BGR);
    }
  } else {
    for (char& c : name) {
      if (c == '\\') c = '/';
    }
    if (base_dir.empty()) {
      *why = source + ": " + material + " texture '" + name + "': no directory to look it up in";
      return -2;
    }
    std::string path = (!name.empty() && name[0] == '/') ? name : base_dir + "/" + name;
    if (!fileExists(path) && !name.empty() && name[0] != '/') {
      // Where Gazebo looks too: the model's materials/textures/, by path, then by file name.
      const std::size_t slash = name.find_last_of('/');
      const std::string file = slash == std::string::npos ? name : name.substr(slash + 1);
      for (std::size_t i = 0; i < 2 * texture_dirs.size() && !fileExists(path); ++i) {
        const std::string candidate = texture_dirs[i / 2] + "/" + (i % 2 == 0 ? name : file);
        if (fileExists(candidate)) path = candidate;
      }
    }
    if (fileExists(path)) bgr = readImage(path);
    if (bgr.empty()) {
      std::string also;
      for (const std::string& dir : texture_dirs) also += (also.empty() ? "" : ", ") + dir + "/";
      *why = source + ": " + material + " texture (map_Kd / diffuse): cannot read image '" + path +
             "'" + (also.empty() ? std::string() : " (nor found in " + also + ")");
      return -2;
    }
    name = path;
  }
  if (bgr.empty()) {
    *why = source + ": " + material + " texture '" + name + "': cannot decode the image";
    return -2;
  }
  for (std::size_t i = 0; i < scene->textures.size(); ++i) {
    if (scene->textures[i].name == name) return static_cast<int>(i);
  }
  Texture tex;
  tex.name = name;
  cv::cvtColor(bgr, tex.rgb, cv::COLOR_BGR2RGB);
  scene->textures.push_back(tex);
  return static_cast<int>(scene->textures.size()) - 1;
}

/// The rotation U from the importer's coordinates to z up. Assimp converts every COLLADA
/// document from its <up_axis> (X_UP, Z_UP) to Y_UP (and applies its <unit meter>), so a
/// COLLADA file's own axis is honoured by rotating that y-up output back to z up.
Eigen::Matrix3d upRotation(UpAxis up_axis, bool collada) {
  Eigen::Matrix3d U = Eigen::Matrix3d::Identity();
  if (up_axis == UpAxis::kYUp || (up_axis == UpAxis::kFromFile && collada)) {
    U << 1, 0, 0, 0, 0, -1, 0, 1, 0;  // y up -> z up (x stays)
  }
  return U;
}

MeshFileImport importOf(const MeshPlacement& placement) {
  MeshFileImport import;
  import.A_W_Z = placement.T_W_M;
  import.scale_F = placement.scale;
  import.role = placement.role;
  import.up_axis = placement.up_axis;
  return import;
}

bool convertScene(const aiScene* ai, const std::string& source, const std::string& base_dir,
                  const MeshFileImport& placement, bool collada, Scene* scene, std::string* why) {
  if (ai == nullptr || ai->mNumMeshes == 0) {
    *why = source + ": the model has no meshes";
    return false;
  }
  // Scale in the file frame, then its up axis -> z up, then the placement's affine map.
  const Eigen::Matrix3d A = placement.A_W_Z.linear() * upRotation(placement.up_axis, collada) *
                            placement.scale_F.asDiagonal();
  const Eigen::Vector3d t = placement.A_W_Z.translation();
  if (!placement.scale_F.allFinite() || (placement.scale_F.array() == 0.0).any() ||
      !A.allFinite() || !t.allFinite() || !(std::abs(A.determinant()) > 1e-18)) {
    *why = source + ": placement: scale must be finite and non-zero, the pose invertible";
    return false;
  }
  const Eigen::Matrix3d A_normal = A.inverse().transpose();
  const bool mirror = A.determinant() < 0.0;
  std::size_t total_vertices = 0;
  std::size_t added = 0;
  for (unsigned mi = 0; mi < ai->mNumMeshes; ++mi) {
    const aiMesh* am = ai->mMeshes[mi];
    if (am == nullptr || !(am->mPrimitiveTypes & aiPrimitiveType_TRIANGLE) || am->mNumFaces == 0) {
      continue;  // points and lines are not surfaces
    }
    total_vertices += am->mNumVertices;
    if (total_vertices > kMaxVertices) {
      *why = source + ": more than 20 million vertices";
      return false;
    }
    Mesh mesh;
    mesh.name = source + (am->mName.length > 0 ? std::string("#") + am->mName.C_Str() : "");
    mesh.role = placement.role;
    if (am->mMaterialIndex < ai->mNumMaterials) {
      const aiMaterial* mat = ai->mMaterials[am->mMaterialIndex];
      aiColor4D diffuse;
      if (aiGetMaterialColor(mat, AI_MATKEY_COLOR_DIFFUSE, &diffuse) == AI_SUCCESS) {
        mesh.color_rgb = Eigen::Vector3f(diffuse.r, diffuse.g, diffuse.b);
        if (!mesh.color_rgb.allFinite()) mesh.color_rgb.setConstant(0.7f);
        mesh.color_rgb = mesh.color_rgb.cwiseMax(0.f).cwiseMin(1.f);
      }
      const int tex =
          loadMaterialTexture(ai, mat, base_dir, placement.texture_dirs, source, scene, why);
      if (tex == -2) return false;
      if (tex >= 0 && am->HasTextureCoords(0)) {
        mesh.texture = tex;
        // A textured material is usually white-lit: keep the texture's own colours.
        if (mesh.color_rgb.maxCoeff() < 0.05f) mesh.color_rgb.setOnes();
      }
    }
    mesh.positions_W.reserve(am->mNumVertices);
    for (unsigned v = 0; v < am->mNumVertices; ++v) {
      const aiVector3D& p = am->mVertices[v];
      const Eigen::Vector3d p_W = A * Eigen::Vector3d(p.x, p.y, p.z) + t;
      mesh.positions_W.push_back(p_W.cast<float>());
      Eigen::Vector3d n = Eigen::Vector3d::UnitZ();
      if (am->HasNormals()) {
        const aiVector3D& an = am->mNormals[v];
        n = A_normal * Eigen::Vector3d(an.x, an.y, an.z);
        n = (n.allFinite() && n.norm() > 1e-12) ? n.normalized() : Eigen::Vector3d::UnitZ();
      }
      mesh.normals_W.push_back(n.cast<float>());
      if (mesh.texture >= 0) {
        const aiVector3D& uv = am->mTextureCoords[0][v];
        mesh.uvs.emplace_back(uv.x, uv.y);
      }
    }
    for (unsigned f = 0; f < am->mNumFaces; ++f) {
      const aiFace& face = am->mFaces[f];
      if (face.mNumIndices != 3) continue;
      bool ok = true;
      for (unsigned k = 0; k < 3; ++k) ok = ok && face.mIndices[k] < am->mNumVertices;
      if (!ok) continue;
      mesh.indices.push_back(face.mIndices[0]);
      mesh.indices.push_back(mirror ? face.mIndices[2] : face.mIndices[1]);
      mesh.indices.push_back(mirror ? face.mIndices[1] : face.mIndices[2]);
    }
    std::string reason;
    if (!mesh.isValid(&reason)) {
      *why = source + ": " + reason;
      return false;
    }
    if (mesh.indices.empty()) continue;
    scene->meshes.push_back(std::move(mesh));
    ++added;
  }
  if (added == 0) {
    *why = source + ": the model has no triangles";
    return false;
  }
  return true;
}

}  // namespace

namespace internal {

bool importMeshFile(const std::string& path, const MeshFileImport& import, Scene* scene,
                    std::string* why) {
  std::string reason;
  std::ifstream in(path, std::ios::binary);
  if (!fileExists(path) || !in) {
    if (why != nullptr) *why = path + ": cannot open the model file";
    return false;
  }
  std::vector<char> head(1 << 16);
  in.read(head.data(), static_cast<std::streamsize>(head.size()));
  in.clear();
  in.seekg(0, std::ios::end);
  const std::size_t file_size = static_cast<std::size_t>(std::max<std::streamoff>(0, in.tellg()));
  // The header check reads at most min(file_size, 64 KiB) bytes, all inside head.
  std::string header_why;
  if (!plyHeaderPlausible(head.data(), file_size, &header_why)) {
    if (why != nullptr) *why = path + ": " + header_why;
    return false;
  }
  const bool collada = hasExtension(path, ".dae") ||
                       looksLikeCollada(head.data(), std::min<std::size_t>(file_size, head.size()));
  if (collada) {
    in.seekg(0, std::ios::beg);
    const std::string doc((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (!colladaPlausible(doc.data(), doc.size(), &header_why)) {
      if (why != nullptr) *why = path + ": " + header_why;
      return false;
    }
  }
  Assimp::Importer importer;
  const aiScene* ai = postProcess(&importer, importer.ReadFile(path, kReadFlags), &reason);
  if (ai == nullptr) {
    reason = path + ": cannot load the model: " + reason;
  } else if (convertScene(ai, path, dirOf(path), import, collada, scene, &reason)) {
    return true;
  }
  if (why != nullptr) *why = reason;
  return false;
}

}  // namespace internal

bool appendMeshFile(const std::string& path, const MeshPlacement& placement, Scene* scene,
                    std::string* why) {
  return internal::importMeshFile(path, importOf(placement), scene, why);
}

bool appendMeshMemory(const void* data, std::size_t size, const std::string& ext_hint,
                      const std::string& base_dir, const MeshPlacement& placement, Scene* scene,
                      std::string* why) {
  std::string reason;
  const std::string source = "<memory." + ext_hint + ">";
  if (data == nullptr || size == 0) {
    if (why != nullptr) *why = source + ": empty buffer";
    return false;
  }
  if (!plyHeaderPlausible(static_cast<const char*>(data), size, &reason)) {
    if (why != nullptr) *why = source + ": " + reason;
    return false;
  }
  const bool collada = hasExtension("." + ext_hint, ".dae") ||
                       looksLikeCollada(static_cast<const char*>(data), size);
  if (collada && !colladaPlausible(static_cast<const char*>(data), size, &reason)) {
    if (why != nullptr) *why = source + ": " + reason;
    return false;
  }
  Assimp::Importer importer;
  const aiScene* ai = postProcess(
      &importer, importer.ReadFileFromMemory(data, size, kReadFlags, ext_hint.c_str()), &reason);
  if (ai == nullptr) {
    reason = source + ": cannot load the model: " + reason;
  } else if (convertScene(ai, source, base_dir, importOf(placement), collada, scene, &reason)) {
    return true;
  }
  if (why != nullptr) *why = reason;
  return false;
}

}  // namespace sim
}  // namespace active_mvs
