/// \file
/// Reader for the GTSPLIB `.gtsp` format (TSPLIB header + GTSP_SET_SECTION), e.g.
/// ../shared/data/gtsp/39rat195.gtsp. Supported EDGE_WEIGHT_TYPEs: EUC_2D, CEIL_2D, EUC_3D,
/// ATT and EXPLICIT with EDGE_WEIGHT_FORMAT FULL_MATRIX, UPPER_DIAG_ROW, LOWER_DIAG_ROW,
/// UPPER_ROW or LOWER_ROW. Distances follow TSPLIB (EUC: nint of the Euclidean distance).
#pragma once

#include <istream>
#include <string>

#include "active_mvs/planning/gtsp.h"

namespace active_mvs {
namespace planning {

/// A parsed `.gtsp` file: the problem (closed tour, dense cost matrix, 0-based node ids)
/// and its header fields.
struct GtspInstance {
  std::string name;
  /// TYPE field, upper-cased: GTSP, AGTSP, or TSP / ATSP (then the clusters come from
  /// GTSP_SETS all the same).
  std::string type;
  std::string type_note;  ///< a note in parentheses after the TYPE ("M.~Hofmeister"), or empty
  std::string comment;
  GtspProblem problem;  ///< num_nodes = DIMENSION, clusters = GTSP_SETS (0-based nodes)
};

/// Parses a `.gtsp` stream. On error returns false and sets *error to
/// "<source_name>:<line>: <what>" (line numbers are 1-based).
bool parseGtsplib(std::istream& in, const std::string& source_name, GtspInstance* out,
                  std::string* error);

/// Reads and parses the file at path (see parseGtsplib).
bool readGtsplib(const std::string& path, GtspInstance* out, std::string* error);

}  // namespace planning
}  // namespace active_mvs
