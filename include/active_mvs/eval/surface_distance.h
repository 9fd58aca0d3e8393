/// \file
/// Nearest distances from points to a surface (triangles) or to a point set, through a
/// uniform hash grid: what the accuracy and completeness metrics need (DESIGN.md, Metrics).
#pragma once

#include <array>
#include <cstdint>
#include <limits>
#include <unordered_map>
#include <vector>

#include <Eigen/Core>

namespace active_mvs {
namespace eval {

/// The point of triangle (a, b, c) closest to p (any triangle, degenerate ones included).
Eigen::Vector3d closestPointOnTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                       const Eigen::Vector3d& b, const Eigen::Vector3d& c);

/// Exact nearest distance to a set of triangles or points. Each primitive is stored in the
/// grid cells it touches; a query searches shells of cells around the query's cell until no
/// unsearched cell can hold anything closer.
class SurfaceDistance {
 public:
  /// The surface of a mesh; triangles with an index out of range are ignored.
  static SurfaceDistance fromMesh(const std::vector<Eigen::Vector3f>& positions,
                                  const std::vector<std::array<std::uint32_t, 3>>& triangles,
                                  double cell_m);
  /// A point set (distances to the nearest point).
  static SurfaceDistance fromPoints(const std::vector<Eigen::Vector3f>& points, double cell_m);

  /// Distance (m) from p_W to the nearest primitive, or +infinity if none is within max_m.
  double distance(const Eigen::Vector3d& p_W,
                  double max_m = std::numeric_limits<double>::infinity()) const;

  /// distance() for many points, on num_threads threads.
  std::vector<double> distances(const std::vector<Eigen::Vector3f>& points_W, double max_m,
                                int num_threads = 2) const;

  std::size_t primitiveCount() const { return is_mesh_ ? triangles_.size() : points_.size(); }
  bool empty() const { return primitiveCount() == 0; }
  double cellSize() const { return cell_m_; }

 private:
  using Key = std::int64_t;
  Key key(int x, int y, int z) const;
  Eigen::Vector3i cellOf(const Eigen::Vector3d& p) const;
  double primitiveDistance(std::uint32_t i, const Eigen::Vector3d& p) const;

  double cell_m_ = 0.25;
  bool is_mesh_ = false;
  std::vector<Eigen::Vector3d> points_;                       ///< points, or mesh vertices
  std::vector<std::array<std::uint32_t, 3>> triangles_;       ///< mesh only
  std::unordered_map<Key, std::vector<std::uint32_t>> grid_;  ///< cell -> primitives
  Eigen::Vector3i min_cell_ = Eigen::Vector3i::Zero(), max_cell_ = Eigen::Vector3i::Zero();
};

}  // namespace eval
}  // namespace active_mvs
