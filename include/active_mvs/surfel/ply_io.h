/// \file
/// Surfels to and from PLY (through common/ply.h, binary little endian): one `vertex` element
/// with float x y z, float nx ny nz, uchar red green blue, float radius, float weight (world
/// frame, metres). Readable by MeshLab / CloudCompare / Open3D (an oriented, coloured cloud).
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

/// Reads a PLY written by writePly (or any PLY common::readPly reads: ASCII or binary, any
/// property order and types; absent normals, colours, radius or weight keep the Surfel
/// defaults). False with the reason in *why.
bool readPly(const std::string& path, std::vector<Surfel>* surfels, std::string* why);

}  // namespace surfel
}  // namespace active_mvs
