/// \file
/// Surfels to and from PLY (binary little endian): one `vertex` element with float x y z,
/// float nx ny nz, uchar red green blue, float radius, float weight (world frame, metres).
/// Readable by MeshLab / CloudCompare / Open3D (as an oriented, coloured point cloud).
#pragma once

#include <string>
#include <vector>

#include "active_mvs/surfel/surfel.h"
#include "active_mvs/surfel/surfel_map.h"

namespace active_mvs {
namespace surfel {

/// Writes the live surfels of map to path (through a temporary file renamed into place).
/// False with the reason in *why (e.g. an unwritable path); never throws.
bool writePly(const std::string& path, const SurfelMap& map, std::string* why);
/// Writes surfels to path, as above.
bool writePly(const std::string& path, const std::vector<Surfel>& surfels, std::string* why);

/// Reads a PLY written by writePly (binary little endian or ASCII with the same vertex
/// properties, any order; unknown properties are skipped). Fills position, normal, colour,
/// radius and weight; false with the reason in *why.
bool readPly(const std::string& path, std::vector<Surfel>* surfels, std::string* why);

}  // namespace surfel
}  // namespace active_mvs
