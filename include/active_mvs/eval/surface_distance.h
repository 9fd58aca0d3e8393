/// \file
/// Nearest distances from points to a surface (triangles) or to a point set, through a
/// bounding-volume hierarchy: what the accuracy and completeness metrics need (DESIGN.md,
/// Metrics).
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <limits>
#include <vector>

#include <Eigen/Core>

namespace active_mvs {
namespace eval {

/// The point of triangle (a, b, c) closest to p (any triangle, degenerate ones included).
Eigen::Vector3d closestPointOnTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                       const Eigen::Vector3d& b, const Eigen::Vector3d& c);

/// Exact nearest distance to a set of triangles or points. The primitives sit in the leaves
/// of a binary tree of axis-aligned boxes (built by the surface area heuristic over binned
/// centroids); a query descends nearest box first and skips every box that is no closer
/// than the best primitive so far (or than max_m). A query costs about the logarithm of the
/// primitive count near the surface, and stays cheap far from it, whatever the size of the
/// triangles. The distance is the minimum over all primitives of |closestPointOnTriangle(p,
/// ...) - p| (or |point - p|), bit for bit the brute-force value: boxes within 1 um of the
/// best distance are still searched, which covers the rounding of box and triangle distances.
class SurfaceDistance {
 public:
  /// Called now and then by distances(): points done, of total.
  using Progress = std::function<void(std::size_t done, std::size_t total)>;

  /// The surface of a mesh; triangles with an index out of range or a non-finite vertex are
  /// ignored. cell_m is not used (the tree needs no cell size; kept for callers).
  static SurfaceDistance fromMesh(const std::vector<Eigen::Vector3f>& positions,
                                  const std::vector<std::array<std::uint32_t, 3>>& triangles,
                                  double cell_m = 0.0);
  /// A point set (distances to the nearest point); non-finite points are ignored. cell_m is
  /// not used.
  static SurfaceDistance fromPoints(const std::vector<Eigen::Vector3f>& points,
                                    double cell_m = 0.0);

  /// Distance (m) from p_W to the nearest primitive, or +infinity if none is within max_m.
  double distance(const Eigen::Vector3d& p_W,
                  double max_m = std::numeric_limits<double>::infinity()) const;

  /// distance() for many points, on num_threads threads. progress (if set) is called from
  /// the calling thread at the start, about every progress_interval_s seconds, and at the end.
  std::vector<double> distances(const std::vector<Eigen::Vector3f>& points_W, double max_m,
                                int num_threads = 2, const Progress& progress = Progress(),
                                double progress_interval_s = 5.0) const;

  std::size_t primitiveCount() const { return is_mesh_ ? triangles_.size() : points_.size(); }
  bool empty() const { return primitiveCount() == 0; }
  /// Nodes of the tree (for tests and benchmarks).
  std::size_t nodeCount() const { return nodes_.size(); }

 private:
  /// A node: its box; an inner node's children are this + 1 and `first`, a leaf holds
  /// primitives [first, first + count) of the reordered arrays.
  struct Node {
    Eigen::Vector3d lo, hi;
    std::uint32_t first = 0;  ///< leaf: first primitive; inner: index of the second child
    std::uint32_t count = 0;  ///< leaf: primitive count (> 0); inner: 0
  };
  struct Triangle {
    Eigen::Vector3d a, b, c;
  };
  /// Builds the tree over the primitives whose boxes are given (reorders the primitives).
  void build(std::vector<Eigen::Vector3d> lo, std::vector<Eigen::Vector3d> hi);
  /// The smallest squared distance from p to a primitive among the boxes within limit2 of p
  /// (+infinity if there is none); the search starts from primitive *hint (if valid), and
  /// *hint becomes the nearest primitive found.
  double nearest2(const Eigen::Vector3d& p, double limit2, std::uint32_t* hint) const;
  double primitiveDistance2(std::uint32_t i, const Eigen::Vector3d& p) const;

  bool is_mesh_ = false;
  std::vector<Eigen::Vector3d> points_;  ///< points (point set only), in tree order
  std::vector<Triangle> triangles_;      ///< mesh only, in tree order
  std::vector<Node> nodes_;              ///< nodes_[0] is the root
};

}  // namespace eval
}  // namespace active_mvs
