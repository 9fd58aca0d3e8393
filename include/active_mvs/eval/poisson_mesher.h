/// \file
/// Screened Poisson surface reconstruction (Kazhdan & Hoppe 2013, through PCL's
/// pcl::Poisson with a point weight) of oriented points, e.g. the surfels, trimmed to where
/// there is data: the "Poisson-meshed model" the metrics measure (DESIGN.md, Metrics) and
/// the tentative surface of PAPER.md section V.B. PCL stays inside the .cpp.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "active_mvs/common/ply.h"

namespace active_mvs {
namespace eval {

class PoissonMesher {
 public:
  struct Config {
    int depth = 9;                  ///< octree depth (grid <= 2^depth per side)
    float point_weight = 4.0f;      ///< screening weight (0: the unscreened method)
    float samples_per_node = 1.5f;  ///< minimum points per octree node (noise robustness)
    float scale = 1.1f;             ///< reconstruction cube / bounding cube of the points
    /// Output vertices farther than this from every input point are removed with their
    /// triangles (Poisson closes the surface where there is no data); <= 0 keeps all.
    double trim_distance_m = 0.3;
    /// Points outside this box are dropped before meshing (empty, the default: all kept).
    /// The octree spans the points' bounding cube, so a ground apron far beyond the target
    /// coarsens every cell: the church's surfels reach 80 m out, and depth 9 then has cells
    /// of 0.34 m instead of 0.14 m over its 64 m exploration box.
    Eigen::AlignedBox3f crop;
    bool isValid(std::string* why = nullptr) const;
  };

  explicit PoissonMesher(const Config& config) : config_(config) {}

  /// Meshes the points (with unit normals pointing out of the surface, one per point);
  /// non-finite points are skipped. False (and why) with fewer than 10 valid points, a
  /// normal count that differs, or a reconstruction that yields no triangle.
  bool mesh(const std::vector<Eigen::Vector3f>& points_W,
            const std::vector<Eigen::Vector3f>& normals_W, common::PlyData* mesh,
            std::string* why) const;

 private:
  Config config_;
};

}  // namespace eval
}  // namespace active_mvs
