/// \file
/// PLY files (Turk's polygon file format): the one reader and writer of the project, for
/// ground-truth exports, surfel models, Poisson meshes and the evaluation. Reads ascii,
/// binary_little_endian and binary_big_endian with any scalar property types; writes binary
/// little-endian.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

namespace active_mvs {
namespace common {

/// The vertices (and triangles) of a PLY file. Optional parts are empty when absent.
struct PlyData {
  std::vector<Eigen::Vector3f> positions;               ///< vertex x y z
  std::vector<Eigen::Vector3f> normals;                 ///< vertex nx ny nz (or empty)
  std::vector<std::array<std::uint8_t, 3>> colors_rgb;  ///< vertex red green blue (or empty)
  /// Further scalar vertex properties by name (e.g. radius, weight), one value per vertex.
  std::vector<std::pair<std::string, std::vector<float>>> vertex_scalars;
  /// Triangles (polygons are split into fans on reading).
  std::vector<std::array<std::uint32_t, 3>> triangles;
  std::vector<std::string> comments;

  /// The values of a named scalar vertex property, nullptr if absent.
  const std::vector<float>* scalar(const std::string& name) const;
};

/// Reads a PLY file. On failure returns false and says what is wrong in *why: the header
/// line number for a malformed header, the element and index for bad data, "truncated" for
/// a short file. Vertices need x, y and z; face indices must be in range.
bool readPly(const std::string& path, PlyData* data, std::string* why);

/// Parses PLY bytes (what readPly does after reading the file); `name` prefixes messages.
bool parsePly(const std::string& bytes, const std::string& name, PlyData* data, std::string* why);

/// Writes data as binary little-endian PLY: x y z [nx ny nz] [red green blue] [scalars],
/// then faces as `list uchar int vertex_indices`. Every optional array must be empty or
/// have one entry per vertex. Returns false (and why) for inconsistent sizes or I/O errors.
/// Written through a temporary file renamed into place (common::writeFileAtomically): a
/// reader never sees half a model, and a failed write keeps the file that was there.
bool writePly(const std::string& path, const PlyData& data, std::string* why);

}  // namespace common
}  // namespace active_mvs
