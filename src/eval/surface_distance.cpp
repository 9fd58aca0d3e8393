#include "active_mvs/eval/surface_distance.h"

#include <algorithm>
#include <cmath>
#include <thread>

namespace active_mvs {
namespace eval {

Eigen::Vector3d closestPointOnTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                       const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  // Which Voronoi region of the triangle p falls in, from the signs of dot products with
  // the edges; the closest point is a vertex, a point on an edge, or inside the face.
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0.0 && d2 <= 0.0) return a;
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0.0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0) {
    const double den = d1 - d3;
    return den > 0.0 ? Eigen::Vector3d(a + (d1 / den) * ab) : a;
  }
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0.0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0) {
    const double den = d2 - d6;
    return den > 0.0 ? Eigen::Vector3d(a + (d2 / den) * ac) : a;
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0) {
    const double den = (d4 - d3) + (d5 - d6);
    return den > 0.0 ? Eigen::Vector3d(b + ((d4 - d3) / den) * (c - b)) : b;
  }
  const double sum = va + vb + vc;
  if (!(sum > 0.0)) {
    // Degenerate (collinear) triangle that slipped through: the closest of its edges.
    auto onSegment = [&](const Eigen::Vector3d& s, const Eigen::Vector3d& t) {
      const Eigen::Vector3d d = t - s;
      const double len2 = d.squaredNorm();
      const double u = len2 > 0.0 ? std::clamp((p - s).dot(d) / len2, 0.0, 1.0) : 0.0;
      return Eigen::Vector3d(s + u * d);
    };
    Eigen::Vector3d best = onSegment(a, b);
    for (const Eigen::Vector3d& q : {onSegment(b, c), onSegment(c, a)}) {
      if ((q - p).squaredNorm() < (best - p).squaredNorm()) best = q;
    }
    return best;
  }
  const double v = vb / sum, w = vc / sum;
  return a + v * ab + w * ac;
}

SurfaceDistance::Key SurfaceDistance::key(int x, int y, int z) const {
  constexpr std::int64_t kOffset = 1 << 20;
  constexpr std::int64_t kMask = (1 << 21) - 1;
  return (((x + kOffset) & kMask) << 42) | (((y + kOffset) & kMask) << 21) |
         ((z + kOffset) & kMask);
}

Eigen::Vector3i SurfaceDistance::cellOf(const Eigen::Vector3d& p) const {
  return Eigen::Vector3i(static_cast<int>(std::floor(p.x() / cell_m_)),
                         static_cast<int>(std::floor(p.y() / cell_m_)),
                         static_cast<int>(std::floor(p.z() / cell_m_)));
}

double SurfaceDistance::primitiveDistance(std::uint32_t i, const Eigen::Vector3d& p) const {
  if (!is_mesh_) return (points_[i] - p).norm();
  const auto& t = triangles_[i];
  return (closestPointOnTriangle(p, points_[t[0]], points_[t[1]], points_[t[2]]) - p).norm();
}

SurfaceDistance SurfaceDistance::fromPoints(const std::vector<Eigen::Vector3f>& points,
                                            double cell_m) {
  SurfaceDistance d;
  d.cell_m_ = cell_m > 0.0 ? cell_m : 0.25;
  d.is_mesh_ = false;
  bool first = true;
  for (const Eigen::Vector3f& pf : points) {
    const Eigen::Vector3d p = pf.cast<double>();
    if (!p.allFinite()) continue;
    const Eigen::Vector3i c = d.cellOf(p);
    d.grid_[d.key(c.x(), c.y(), c.z())].push_back(static_cast<std::uint32_t>(d.points_.size()));
    d.points_.push_back(p);
    d.min_cell_ = first ? c : Eigen::Vector3i(d.min_cell_.cwiseMin(c));
    d.max_cell_ = first ? c : Eigen::Vector3i(d.max_cell_.cwiseMax(c));
    first = false;
  }
  return d;
}

SurfaceDistance SurfaceDistance::fromMesh(
    const std::vector<Eigen::Vector3f>& positions,
    const std::vector<std::array<std::uint32_t, 3>>& triangles, double cell_m) {
  SurfaceDistance d;
  d.cell_m_ = cell_m > 0.0 ? cell_m : 0.25;
  d.is_mesh_ = true;
  d.points_.reserve(positions.size());
  for (const Eigen::Vector3f& p : positions) d.points_.push_back(p.cast<double>());
  // A cell holds a triangle when the triangle comes within the cell's circumscribed
  // sphere: a superset of the cells the triangle intersects.
  const double reach = 0.5 * std::sqrt(3.0) * d.cell_m_ * (1.0 + 1e-9);
  bool first = true;
  for (const auto& t : triangles) {
    if (t[0] >= positions.size() || t[1] >= positions.size() || t[2] >= positions.size()) continue;
    const Eigen::Vector3d& a = d.points_[t[0]];
    const Eigen::Vector3d& b = d.points_[t[1]];
    const Eigen::Vector3d& c = d.points_[t[2]];
    if (!a.allFinite() || !b.allFinite() || !c.allFinite()) continue;
    const auto index = static_cast<std::uint32_t>(d.triangles_.size());
    d.triangles_.push_back(t);
    const Eigen::Vector3i lo = d.cellOf(a.cwiseMin(b).cwiseMin(c));
    const Eigen::Vector3i hi = d.cellOf(a.cwiseMax(b).cwiseMax(c));
    for (int x = lo.x(); x <= hi.x(); ++x) {
      for (int y = lo.y(); y <= hi.y(); ++y) {
        for (int z = lo.z(); z <= hi.z(); ++z) {
          const Eigen::Vector3d centre = (Eigen::Vector3d(x, y, z).array() + 0.5) * d.cell_m_;
          if ((closestPointOnTriangle(centre, a, b, c) - centre).norm() > reach) continue;
          d.grid_[d.key(x, y, z)].push_back(index);
        }
      }
    }
    d.min_cell_ = first ? lo : Eigen::Vector3i(d.min_cell_.cwiseMin(lo));
    d.max_cell_ = first ? hi : Eigen::Vector3i(d.max_cell_.cwiseMax(hi));
    first = false;
  }
  return d;
}

double SurfaceDistance::distance(const Eigen::Vector3d& p, double max_m) const {
  const double inf = std::numeric_limits<double>::infinity();
  if (empty() || !p.allFinite()) return inf;
  const Eigen::Vector3i c = cellOf(p);
  // Beyond this shell radius no cell of the grid is left.
  const int last = std::max({std::abs(c.x() - min_cell_.x()), std::abs(c.x() - max_cell_.x()),
                             std::abs(c.y() - min_cell_.y()), std::abs(c.y() - max_cell_.y()),
                             std::abs(c.z() - min_cell_.z()), std::abs(c.z() - max_cell_.z())});
  double best = inf;
  auto visit = [&](int x, int y, int z) {
    const auto it = grid_.find(key(x, y, z));
    if (it == grid_.end()) return;
    for (std::uint32_t i : it->second) best = std::min(best, primitiveDistance(i, p));
  };
  for (int r = 0; r <= last; ++r) {
    // After shell r, anything unsearched is at least r cells away.
    if ((r - 1) * cell_m_ > max_m) break;
    const int x0 = std::max(c.x() - r, min_cell_.x()), x1 = std::min(c.x() + r, max_cell_.x());
    const int y0 = std::max(c.y() - r, min_cell_.y()), y1 = std::min(c.y() + r, max_cell_.y());
    for (int x = x0; x <= x1; ++x) {
      for (int y = y0; y <= y1; ++y) {
        if (std::abs(x - c.x()) == r || std::abs(y - c.y()) == r) {
          const int z0 = std::max(c.z() - r, min_cell_.z()),
                    z1 = std::min(c.z() + r, max_cell_.z());
          for (int z = z0; z <= z1; ++z) visit(x, y, z);
        } else {
          if (c.z() - r >= min_cell_.z()) visit(x, y, c.z() - r);
          if (r > 0 && c.z() + r <= max_cell_.z()) visit(x, y, c.z() + r);
        }
      }
    }
    if (best <= r * cell_m_) break;
  }
  return best <= max_m ? best : inf;
}

std::vector<double> SurfaceDistance::distances(const std::vector<Eigen::Vector3f>& points_W,
                                               double max_m, int num_threads) const {
  std::vector<double> out(points_W.size(), std::numeric_limits<double>::infinity());
  const int n = std::max(1, num_threads);
  auto work = [&](int k) {
    for (std::size_t i = static_cast<std::size_t>(k); i < points_W.size();
         i += static_cast<std::size_t>(n))
      out[i] = distance(points_W[i].cast<double>(), max_m);
  };
  std::vector<std::thread> threads;
  for (int k = 1; k < n; ++k) threads.emplace_back(work, k);
  work(0);
  for (std::thread& t : threads) t.join();
  return out;
}

}  // namespace eval
}  // namespace active_mvs
