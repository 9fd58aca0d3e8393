#include "active_mvs/eval/surface_distance.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <mutex>

#include "active_mvs/common/parallel_for.h"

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

namespace {

constexpr int kBins = 16;              ///< centroid bins per axis for the surface area heuristic
constexpr std::uint32_t kMaxLeaf = 8;  ///< most primitives in a leaf
/// Below this depth nodes are halved at the median (so no tree is deeper than this plus 32:
/// the query's fixed stack).
constexpr int kSahDepth = 96;
constexpr int kMaxDepth = kSahDepth + 40;
/// Boxes closer than the best distance + this are searched: covers the rounding of the box
/// and triangle distances, so that pruning never skips a primitive the brute force picks.
constexpr double kSlackM = 1e-6;

double halfArea(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  const Eigen::Vector3d e = (hi - lo).cwiseMax(0.0);
  return e.x() * e.y() + e.y() * e.z() + e.z() * e.x();
}

double boxDistance2(const Eigen::Vector3d& p, const Eigen::Vector3d& lo,
                    const Eigen::Vector3d& hi) {
  return (lo - p).cwiseMax(p - hi).cwiseMax(0.0).squaredNorm();
}

/// The pruning bound for a best squared distance d2.
double bound2For(double d2) {
  const double d = std::sqrt(d2) + kSlackM;
  return d * d;
}

}  // namespace

void SurfaceDistance::build(std::vector<Eigen::Vector3d> lo, std::vector<Eigen::Vector3d> hi) {
  nodes_.clear();
  const std::size_t n = lo.size();
  if (n == 0) return;
  // The primitives' boxes, centres and indices side by side, partitioned in place.
  struct Prim {
    Eigen::Vector3d lo, hi, centre;
    std::uint32_t index;
  };
  std::vector<Prim> prims(n);
  for (std::size_t i = 0; i < n; ++i)
    prims[i] = {lo[i], hi[i], 0.5 * (lo[i] + hi[i]), static_cast<std::uint32_t>(i)};
  lo.clear();
  lo.shrink_to_fit();
  hi.clear();
  hi.shrink_to_fit();
  nodes_.reserve(2 * (n / 2 + 1));

  struct Task {
    std::uint32_t begin, end;
    int depth;
    std::int64_t parent;  ///< -1 for the root; else the node whose second child this is, or
    bool second;          ///< not (the first child is always the node right after its parent)
  };
  std::vector<Task> tasks{{0u, static_cast<std::uint32_t>(n), 0, -1, false}};
  struct Bin {
    Eigen::Vector3d lo, hi;
    std::uint32_t count;
  };
  const double inf = std::numeric_limits<double>::infinity();
  const Eigen::Vector3d empty_lo = Eigen::Vector3d::Constant(inf), empty_hi = -empty_lo;
  while (!tasks.empty()) {
    const Task task = tasks.back();
    tasks.pop_back();
    const auto index = static_cast<std::uint32_t>(nodes_.size());
    if (task.second) nodes_[static_cast<std::size_t>(task.parent)].first = index;
    Node node;
    node.lo = empty_lo;
    node.hi = empty_hi;
    Eigen::Vector3d c_lo = empty_lo, c_hi = empty_hi;
    for (std::uint32_t k = task.begin; k < task.end; ++k) {
      const Prim& q = prims[k];
      node.lo = node.lo.cwiseMin(q.lo);
      node.hi = node.hi.cwiseMax(q.hi);
      c_lo = c_lo.cwiseMin(q.centre);
      c_hi = c_hi.cwiseMax(q.centre);
    }
    const std::uint32_t count = task.end - task.begin;
    if (count <= 2) {
      node.first = task.begin;
      node.count = count;
      nodes_.push_back(node);
      continue;
    }
    // Binned surface area heuristic over the centroids, all three axes in one pass.
    const double node_area = halfArea(node.lo, node.hi);
    double best_cost = inf;
    int best_axis = -1, best_split = 0;
    Eigen::Vector3d scale = Eigen::Vector3d::Zero();
    for (int axis = 0; axis < 3; ++axis) {
      const double extent = c_hi[axis] - c_lo[axis];
      if (extent > 0.0) scale[axis] = kBins / extent;
    }
    auto binOf = [&](const Prim& q, int axis) {
      return std::min(kBins - 1, static_cast<int>((q.centre[axis] - c_lo[axis]) * scale[axis]));
    };
    if (task.depth < kSahDepth && scale.maxCoeff() > 0.0) {
      std::array<std::array<Bin, kBins>, 3> bins;
      for (auto& axis_bins : bins)
        for (Bin& bin : axis_bins) bin = {empty_lo, empty_hi, 0u};
      for (std::uint32_t k = task.begin; k < task.end; ++k) {
        const Prim& q = prims[k];
        for (int axis = 0; axis < 3; ++axis) {
          Bin& bin = bins[axis][binOf(q, axis)];
          bin.lo = bin.lo.cwiseMin(q.lo);
          bin.hi = bin.hi.cwiseMax(q.hi);
          ++bin.count;
        }
      }
      for (int axis = 0; axis < 3; ++axis) {
        if (!(scale[axis] > 0.0)) continue;
        const std::array<Bin, kBins>& axis_bins = bins[axis];
        // right_cost[s]: area x count of bins s..kBins-1.
        std::array<double, kBins> right_cost{};
        Eigen::Vector3d r_lo = empty_lo, r_hi = empty_hi;
        std::uint32_t r_count = 0;
        for (int b = kBins - 1; b > 0; --b) {
          r_lo = r_lo.cwiseMin(axis_bins[b].lo);
          r_hi = r_hi.cwiseMax(axis_bins[b].hi);
          r_count += axis_bins[b].count;
          right_cost[b] = r_count > 0 ? halfArea(r_lo, r_hi) * r_count : 0.0;
        }
        Eigen::Vector3d l_lo = empty_lo, l_hi = empty_hi;
        std::uint32_t l_count = 0;
        for (int split = 1; split < kBins; ++split) {
          l_lo = l_lo.cwiseMin(axis_bins[split - 1].lo);
          l_hi = l_hi.cwiseMax(axis_bins[split - 1].hi);
          l_count += axis_bins[split - 1].count;
          if (l_count == 0 || l_count == count) continue;
          const double cost = halfArea(l_lo, l_hi) * l_count + right_cost[split];
          if (cost < best_cost) {
            best_cost = cost;
            best_axis = axis;
            best_split = split;
          }
        }
      }
    }
    // A leaf when splitting does not pay (one primitive test costs one node visit).
    if (count <= kMaxLeaf && task.depth < kSahDepth &&
        (best_axis < 0 || node_area + best_cost >= node_area * count)) {
      node.first = task.begin;
      node.count = count;
      nodes_.push_back(node);
      continue;
    }
    std::uint32_t mid = task.begin;
    if (best_axis >= 0) {
      const auto it =
          std::partition(prims.begin() + task.begin, prims.begin() + task.end,
                         [&](const Prim& q) { return binOf(q, best_axis) < best_split; });
      mid = static_cast<std::uint32_t>(it - prims.begin());
    }
    if (mid == task.begin || mid == task.end) {
      // Deep, or all centroids in one bin or at one point: halves at the median of the
      // longest axis.
      int axis = 0;
      (c_hi - c_lo).maxCoeff(&axis);
      mid = task.begin + count / 2;
      std::nth_element(
          prims.begin() + task.begin, prims.begin() + mid, prims.begin() + task.end,
          [axis](const Prim& x, const Prim& y) { return x.centre[axis] < y.centre[axis]; });
    }
    node.count = 0;
    nodes_.push_back(node);
    tasks.push_back({mid, task.end, task.depth + 1, index, true});
    tasks.push_back({task.begin, mid, task.depth + 1, index, false});
  }
  // The primitives in leaf order.
  if (is_mesh_) {
    std::vector<Triangle> sorted(n);
    for (std::size_t k = 0; k < n; ++k) sorted[k] = triangles_[prims[k].index];
    triangles_.swap(sorted);
  } else {
    std::vector<Eigen::Vector3d> sorted(n);
    for (std::size_t k = 0; k < n; ++k) sorted[k] = points_[prims[k].index];
    points_.swap(sorted);
  }
}

double SurfaceDistance::primitiveDistance2(std::uint32_t i, const Eigen::Vector3d& p) const {
  if (!is_mesh_) return (points_[i] - p).squaredNorm();
  const Triangle& t = triangles_[i];
  return (closestPointOnTriangle(p, t.a, t.b, t.c) - p).squaredNorm();
}

SurfaceDistance SurfaceDistance::fromPoints(const std::vector<Eigen::Vector3f>& points,
                                            double /*cell_m*/) {
  SurfaceDistance d;
  d.is_mesh_ = false;
  for (const Eigen::Vector3f& pf : points) {
    const Eigen::Vector3d p = pf.cast<double>();
    if (p.allFinite()) d.points_.push_back(p);
  }
  d.build(d.points_, d.points_);
  return d;
}

SurfaceDistance SurfaceDistance::fromMesh(
    const std::vector<Eigen::Vector3f>& positions,
    const std::vector<std::array<std::uint32_t, 3>>& triangles, double /*cell_m*/) {
  SurfaceDistance d;
  d.is_mesh_ = true;
  std::vector<Eigen::Vector3d> lo, hi;
  for (const auto& t : triangles) {
    if (t[0] >= positions.size() || t[1] >= positions.size() || t[2] >= positions.size()) continue;
    const Triangle tri{positions[t[0]].cast<double>(), positions[t[1]].cast<double>(),
                       positions[t[2]].cast<double>()};
    if (!tri.a.allFinite() || !tri.b.allFinite() || !tri.c.allFinite()) continue;
    d.triangles_.push_back(tri);
    lo.push_back(tri.a.cwiseMin(tri.b).cwiseMin(tri.c));
    hi.push_back(tri.a.cwiseMax(tri.b).cwiseMax(tri.c));
  }
  d.build(std::move(lo), std::move(hi));
  return d;
}

double SurfaceDistance::nearest2(const Eigen::Vector3d& p, double limit2,
                                 std::uint32_t* hint) const {
  const double inf = std::numeric_limits<double>::infinity();
  double best2 = inf, bound2 = limit2;
  // A primitive near the previous query's nearest one gives a tight bound from the start.
  if (*hint < primitiveCount()) {
    best2 = primitiveDistance2(*hint, p);
    bound2 = std::min(bound2, bound2For(best2));
  }
  const Node* nodes = nodes_.data();
  if (boxDistance2(p, nodes[0].lo, nodes[0].hi) > bound2) return best2;
  // Nodes still to search, with their box distances; nearest-first descent.
  std::uint32_t stack_node[kMaxDepth];
  double stack_d2[kMaxDepth];
  int top = 0;
  std::uint32_t n = 0;
  while (true) {
    const Node& node = nodes[n];
    if (node.count == 0) {
      const std::uint32_t a = n + 1, b = node.first;
      const double da = boxDistance2(p, nodes[a].lo, nodes[a].hi);
      const double db = boxDistance2(p, nodes[b].lo, nodes[b].hi);
      const bool a_first = da <= db;
      const std::uint32_t near = a_first ? a : b, far = a_first ? b : a;
      const double d_near = a_first ? da : db, d_far = a_first ? db : da;
      if (d_near <= bound2) {
        if (d_far <= bound2) {
          stack_node[top] = far;
          stack_d2[top] = d_far;
          ++top;
        }
        n = near;
        continue;
      }
    } else {
      for (std::uint32_t i = node.first; i < node.first + node.count; ++i) {
        const double d2 = primitiveDistance2(i, p);
        if (d2 < best2) {
          best2 = d2;
          *hint = i;
          bound2 = std::min(bound2, bound2For(d2));
        }
      }
    }
    // Next: the nearest-pushed node that may still hold something closer.
    bool found = false;
    while (top > 0) {
      --top;
      if (stack_d2[top] <= bound2) {
        n = stack_node[top];
        found = true;
        break;
      }
    }
    if (!found) break;
  }
  return best2;
}

double SurfaceDistance::distance(const Eigen::Vector3d& p, double max_m) const {
  const double inf = std::numeric_limits<double>::infinity();
  if (empty() || !p.allFinite() || !(max_m >= 0.0)) return inf;
  std::uint32_t hint = std::numeric_limits<std::uint32_t>::max();
  const double limit2 = std::isfinite(max_m) ? bound2For(max_m * max_m) : inf;
  const double d = std::sqrt(nearest2(p, limit2, &hint));
  return d <= max_m ? d : inf;
}

std::vector<double> SurfaceDistance::distances(const std::vector<Eigen::Vector3f>& points_W,
                                               double max_m, int num_threads,
                                               const Progress& progress,
                                               double progress_interval_s) const {
  const double inf = std::numeric_limits<double>::infinity();
  const std::size_t total = points_W.size();
  std::vector<double> out(total, inf);
  if (empty() || !(max_m >= 0.0)) {
    if (progress) progress(total, total);
    return out;
  }
  const double limit2 = std::isfinite(max_m) ? bound2For(max_m * max_m) : inf;
  // Chunks of consecutive points (neighbours in the input are usually neighbours in space:
  // each thread starts its search at the nearest primitive of its previous point).
  constexpr std::size_t kChunk = 2048;
  std::atomic<std::size_t> next{0}, done{0};
  std::mutex mutex;
  std::condition_variable finished;
  int running = std::max(1, num_threads);
  auto work = [&]() {
    std::uint32_t hint = std::numeric_limits<std::uint32_t>::max();
    while (true) {
      const std::size_t begin = next.fetch_add(kChunk);
      if (begin >= total) break;
      const std::size_t end = std::min(total, begin + kChunk);
      for (std::size_t i = begin; i < end; ++i) {
        const Eigen::Vector3d p = points_W[i].cast<double>();
        if (!p.allFinite()) continue;
        const double d = std::sqrt(nearest2(p, limit2, &hint));
        out[i] = d <= max_m ? d : inf;
      }
      done.fetch_add(end - begin);
    }
    std::lock_guard<std::mutex> lock(mutex);
    if (--running == 0) finished.notify_all();
  };
  const int n = running;
  if (!progress) {
    common::runOnThreads(n, [&](int) { work(); });
    return out;
  }
  // The calling thread (0) reports, from 0, while n workers search.
  auto report = [&]() {
    progress(0, total);
    const auto interval = std::chrono::duration<double>(std::max(0.05, progress_interval_s));
    std::unique_lock<std::mutex> lock(mutex);
    while (!finished.wait_for(lock, interval, [&] { return running == 0; })) {
      lock.unlock();
      progress(std::min(done.load(), total), total);
      lock.lock();
    }
    lock.unlock();
    progress(total, total);
  };
  common::runOnThreads(n + 1, [&](int thread) {
    if (thread == 0)
      report();
    else
      work();
  });
  return out;
}

}  // namespace eval
}  // namespace active_mvs
