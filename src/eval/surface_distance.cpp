#include "active_mvs/eval/surface_distance.h"

#include <algorithm>
#include <atomic>
#include <cassert>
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
constexpr double kInf = std::numeric_limits<double>::infinity();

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

/// A primitive while the tree is built: its box, the box's centre and its index.
struct Prim {
  Eigen::Vector3d lo, hi, centre;
  std::uint32_t index;
};

/// The box of primitives [begin, end) and the box of their centres.
struct Bounds {
  Eigen::Vector3d lo, hi, centre_lo, centre_hi;
};

/// The bin of a primitive's centre on each axis: kBins bins over the centres' extent (an
/// axis without extent has scale 0: every centre in bin 0).
struct CentroidBins {
  Eigen::Vector3d lo, scale;
  int of(const Prim& q, int axis) const {
    return std::min(kBins - 1, static_cast<int>((q.centre[axis] - lo[axis]) * scale[axis]));
  }
};

/// A split of a node's primitives: those whose centre bin on `axis` is below `bin` go
/// first; its surface area heuristic cost (area x count summed over both sides).
struct Split {
  int axis = -1;  ///< -1: none found
  int bin = 0;
  double cost = std::numeric_limits<double>::infinity();
};

/// The primitives' boxes, centres and indices side by side; frees lo and hi.
std::vector<Prim> makePrims(std::vector<Eigen::Vector3d>* lo, std::vector<Eigen::Vector3d>* hi) {
  assert(lo->size() == hi->size());
  std::vector<Prim> prims(lo->size());
  for (std::size_t i = 0; i < prims.size(); ++i) {
    prims[i] = {(*lo)[i], (*hi)[i], 0.5 * ((*lo)[i] + (*hi)[i]), static_cast<std::uint32_t>(i)};
  }
  lo->clear();
  lo->shrink_to_fit();
  hi->clear();
  hi->shrink_to_fit();
  return prims;
}

Bounds boundsOf(const std::vector<Prim>& prims, std::uint32_t begin, std::uint32_t end) {
  const Eigen::Vector3d empty_lo = Eigen::Vector3d::Constant(kInf), empty_hi = -empty_lo;
  Bounds b{empty_lo, empty_hi, empty_lo, empty_hi};
  for (std::uint32_t k = begin; k < end; ++k) {
    const Prim& q = prims[k];
    b.lo = b.lo.cwiseMin(q.lo);
    b.hi = b.hi.cwiseMax(q.hi);
    b.centre_lo = b.centre_lo.cwiseMin(q.centre);
    b.centre_hi = b.centre_hi.cwiseMax(q.centre);
  }
  return b;
}

CentroidBins centroidBins(const Bounds& b) {
  CentroidBins bins{b.centre_lo, Eigen::Vector3d::Zero()};
  for (int axis = 0; axis < 3; ++axis) {
    const double extent = b.centre_hi[axis] - b.centre_lo[axis];
    if (extent > 0.0) bins.scale[axis] = kBins / extent;
  }
  return bins;
}

/// One bin of the surface area heuristic: the box and count of its primitives.
struct Bin {
  Eigen::Vector3d lo, hi;
  std::uint32_t count;
};
using AxisBins = std::array<Bin, kBins>;

/// The primitives [begin, end) in their centre bins, on all three axes in one pass.
std::array<AxisBins, 3> binPrims(const std::vector<Prim>& prims, std::uint32_t begin,
                                 std::uint32_t end, const CentroidBins& of) {
  const Eigen::Vector3d empty_lo = Eigen::Vector3d::Constant(kInf), empty_hi = -empty_lo;
  std::array<AxisBins, 3> bins;
  for (auto& axis_bins : bins)
    for (Bin& bin : axis_bins) bin = {empty_lo, empty_hi, 0u};
  for (std::uint32_t k = begin; k < end; ++k) {
    const Prim& q = prims[k];
    for (int axis = 0; axis < 3; ++axis) {
      Bin& bin = bins[axis][of.of(q, axis)];
      bin.lo = bin.lo.cwiseMin(q.lo);
      bin.hi = bin.hi.cwiseMax(q.hi);
      ++bin.count;
    }
  }
  return bins;
}

/// The cheapest split between the bins of one axis of a node of `count` primitives, if it
/// is cheaper than *best.
void sweepAxis(const AxisBins& axis_bins, int axis, std::uint32_t count, Split* best) {
  const Eigen::Vector3d empty_lo = Eigen::Vector3d::Constant(kInf), empty_hi = -empty_lo;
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
    if (cost < best->cost) *best = {axis, split, cost};
  }
}

/// The binned surface area heuristic's best split of primitives [begin, end), over the
/// axes on which their centres have an extent.
Split bestSplit(const std::vector<Prim>& prims, std::uint32_t begin, std::uint32_t end,
                const CentroidBins& of) {
  assert(end > begin && of.scale.maxCoeff() > 0.0);  // centroidBins() of these first
  const std::array<AxisBins, 3> bins = binPrims(prims, begin, end, of);
  Split best;
  for (int axis = 0; axis < 3; ++axis) {
    if (of.scale[axis] > 0.0) sweepAxis(bins[axis], axis, end - begin, &best);
  }
  return best;
}

/// Partitions primitives [begin, end) at split s (if any); where that leaves a side empty,
/// halves them at the median centre of the centres' longest axis instead. Returns where
/// the second part starts, strictly inside (begin, end) for end - begin >= 2.
std::uint32_t splitAt(std::vector<Prim>* prims, std::uint32_t begin, std::uint32_t end,
                      const Split& s, const CentroidBins& of, const Bounds& b) {
  std::uint32_t mid = begin;
  if (s.axis >= 0) {
    const auto it = std::partition(prims->begin() + begin, prims->begin() + end,
                                   [&](const Prim& q) { return of.of(q, s.axis) < s.bin; });
    mid = static_cast<std::uint32_t>(it - prims->begin());
  }
  if (mid == begin || mid == end) {
    // Deep, or all centroids in one bin or at one point.
    int axis = 0;
    (b.centre_hi - b.centre_lo).maxCoeff(&axis);
    mid = begin + (end - begin) / 2;
    std::nth_element(
        prims->begin() + begin, prims->begin() + mid, prims->begin() + end,
        [axis](const Prim& x, const Prim& y) { return x.centre[axis] < y.centre[axis]; });
  }
  return mid;
}

/// *v (one entry per primitive) in the primitives' order.
template <class T>
void reorder(const std::vector<Prim>& prims, std::vector<T>* v) {
  std::vector<T> sorted(prims.size());
  for (std::size_t k = 0; k < prims.size(); ++k) sorted[k] = (*v)[prims[k].index];
  v->swap(sorted);
}

}  // namespace

void SurfaceDistance::build(std::vector<Eigen::Vector3d> lo, std::vector<Eigen::Vector3d> hi) {
  nodes_.clear();
  const std::size_t n = lo.size();
  if (n == 0) return;
  std::vector<Prim> prims = makePrims(&lo, &hi);  // partitioned in place from here
  nodes_.reserve(2 * (n / 2 + 1));
  struct Task {
    std::uint32_t begin, end;
    int depth;
    std::int64_t parent;  ///< -1 for the root; else the node whose second child this is, or
    bool second;          ///< not (the first child is always the node right after its parent)
  };
  std::vector<Task> tasks{{0u, static_cast<std::uint32_t>(n), 0, -1, false}};
  while (!tasks.empty()) {
    const Task task = tasks.back();
    tasks.pop_back();
    const auto index = static_cast<std::uint32_t>(nodes_.size());
    if (task.second) nodes_[static_cast<std::size_t>(task.parent)].first = index;
    const Bounds b = boundsOf(prims, task.begin, task.end);
    const std::uint32_t count = task.end - task.begin;
    const CentroidBins bins = centroidBins(b);
    const bool sah = count > 2 && task.depth < kSahDepth && bins.scale.maxCoeff() > 0.0;
    const Split split = sah ? bestSplit(prims, task.begin, task.end, bins) : Split();
    // A leaf for two primitives or fewer, and where splitting does not pay (one primitive
    // test costs one node visit).
    const double area = halfArea(b.lo, b.hi);
    const bool leaf = count <= 2 || (count <= kMaxLeaf && task.depth < kSahDepth &&
                                     (split.axis < 0 || area + split.cost >= area * count));
    const std::uint32_t mid =
        leaf ? task.begin : splitAt(&prims, task.begin, task.end, split, bins, b);
    nodes_.push_back(Node{b.lo, b.hi, leaf ? task.begin : 0u, leaf ? count : 0u});
    if (leaf) continue;
    tasks.push_back({mid, task.end, task.depth + 1, index, true});
    tasks.push_back({task.begin, mid, task.depth + 1, index, false});
  }
  // The primitives in leaf order.
  if (is_mesh_)
    reorder(prims, &triangles_);
  else
    reorder(prims, &points_);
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
