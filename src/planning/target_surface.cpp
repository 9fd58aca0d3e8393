// Target surface extraction, PAPER.md V.B: see target_surface.h for the method and the
// choices that make it fast.
#include "active_mvs/planning/target_surface.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <deque>
#include <limits>
#include <numeric>
#include <sstream>
#include <stdexcept>
#include <unordered_map>

#include "active_mvs/common/stopwatch.h"
#include "active_mvs/common/validation.h"
#include "active_mvs/eval/poisson_mesher.h"

namespace active_mvs {
namespace planning {
namespace {

using Clock = std::chrono::steady_clock;

using common::secondsSince;

/// Coordinates beyond this (m) are treated as corrupt: they would overflow the grid keys.
constexpr double kMaxCoordinate_m = 1e5;
/// m; surfels this far outside the exploration box still shape the surface inside it.
constexpr double kBoxMargin_m = 1.0;

bool inBox(const Eigen::Vector3d& p, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi,
           double margin_m) {
  return (p.array() >= lo.array() - margin_m).all() && (p.array() <= hi.array() + margin_m).all();
}

/// A cell of a regular grid, optionally split by the facing direction of a normal (0-5: the
/// axis of its largest component and that component's sign; -1: not split).
struct CellKey {
  std::int32_t x = 0, y = 0, z = 0, dir = -1;
  bool operator==(const CellKey& o) const {
    return x == o.x && y == o.y && z == o.z && dir == o.dir;
  }
};

struct CellKeyHash {
  std::size_t operator()(const CellKey& k) const {
    std::uint64_t h = static_cast<std::uint32_t>(k.x) * 0x9E3779B97F4A7C15ull;
    h ^= static_cast<std::uint32_t>(k.y) * 0xC2B2AE3D27D4EB4Full + (h << 6) + (h >> 2);
    h ^= static_cast<std::uint32_t>(k.z) * 0x165667B19E3779F9ull + (h << 6) + (h >> 2);
    h ^= static_cast<std::uint32_t>(k.dir + 1) * 0x27D4EB2F165667C5ull + (h << 6) + (h >> 2);
    return static_cast<std::size_t>(h ^ (h >> 31));
  }
};

int facingDirection(const Eigen::Vector3d& n) {
  int axis = 0;
  n.cwiseAbs().maxCoeff(&axis);
  return 2 * axis + (n[axis] < 0.0 ? 1 : 0);
}

CellKey cellOf(const Eigen::Vector3d& p, double cell_m, int dir = -1) {
  CellKey k;
  k.x = static_cast<std::int32_t>(std::floor(p.x() / cell_m));
  k.y = static_cast<std::int32_t>(std::floor(p.y() / cell_m));
  k.z = static_cast<std::int32_t>(std::floor(p.z() / cell_m));
  k.dir = dir;
  return k;
}

/// Averages oriented points per cell (and facing direction); the cells in order of their
/// first point, so the result is deterministic. A cell whose normals cancel (sum shorter
/// than min_normal_agreement of the count) is dropped.
class CellAverager {
 public:
  explicit CellAverager(double cell_m) : cell_m_(cell_m) {}

  void add(const Eigen::Vector3d& p, const Eigen::Vector3d& n) {
    const CellKey key = cellOf(p, cell_m_, facingDirection(n));
    auto it = index_.emplace(key, static_cast<int>(cells_.size())).first;
    if (it->second == static_cast<int>(cells_.size())) cells_.emplace_back();
    Cell& c = cells_[it->second];
    c.sum_p += p;
    c.sum_n += n;
    ++c.count;
  }

  void result(double min_normal_agreement, std::vector<Eigen::Vector3d>* points,
              std::vector<Eigen::Vector3d>* normals) const {
    points->clear();
    normals->clear();
    for (const Cell& c : cells_) {
      const double len = c.sum_n.norm();
      if (!(len > min_normal_agreement * c.count) || !(len > 0.0)) continue;
      points->push_back(c.sum_p / c.count);
      normals->push_back(c.sum_n / len);
    }
  }

 private:
  struct Cell {
    Eigen::Vector3d sum_p = Eigen::Vector3d::Zero();
    Eigen::Vector3d sum_n = Eigen::Vector3d::Zero();
    int count = 0;
  };
  double cell_m_;
  std::unordered_map<CellKey, int, CellKeyHash> index_;
  std::vector<Cell> cells_;
};

/// Points binned on a regular grid (compressed rows: the points of a cell are contiguous in
/// input order), for radius and nearest-point queries.
class PointGrid {
 public:
  PointGrid(const std::vector<Eigen::Vector3d>& points, double cell_m)
      : points_(points), cell_m_(cell_m) {
    std::vector<int> cell_of(points.size());
    std::vector<int> counts;
    for (std::size_t i = 0; i < points.size(); ++i) {
      auto it = cells_.emplace(cellOf(points[i], cell_m_), static_cast<int>(counts.size())).first;
      if (it->second == static_cast<int>(counts.size())) counts.push_back(0);
      cell_of[i] = it->second;
      ++counts[it->second];
    }
    start_.assign(counts.size() + 1, 0);
    for (std::size_t c = 0; c < counts.size(); ++c) start_[c + 1] = start_[c] + counts[c];
    order_.resize(points.size());
    std::vector<int> fill(start_.begin(), start_.end() - 1);
    for (std::size_t i = 0; i < points.size(); ++i)
      order_[fill[cell_of[i]]++] = static_cast<int>(i);
  }

  /// Calls f(index) for each point within radius_m of q.
  template <typename F>
  void forEachWithin(const Eigen::Vector3d& q, double radius_m, F f) const {
    const CellKey lo = cellOf(q - Eigen::Vector3d::Constant(radius_m), cell_m_);
    const CellKey hi = cellOf(q + Eigen::Vector3d::Constant(radius_m), cell_m_);
    const double r2 = radius_m * radius_m;
    CellKey k;
    for (k.x = lo.x; k.x <= hi.x; ++k.x)
      for (k.y = lo.y; k.y <= hi.y; ++k.y)
        for (k.z = lo.z; k.z <= hi.z; ++k.z) {
          auto it = cells_.find(k);
          if (it == cells_.end()) continue;
          for (int j = start_[it->second]; j < start_[it->second + 1]; ++j) {
            const int i = order_[j];
            if ((points_[i] - q).squaredNorm() <= r2) f(i);
          }
        }
  }

  /// The index of the point nearest q within max_m (ties: the lower index), or -1.
  int nearest(const Eigen::Vector3d& q, double max_m) const {
    const CellKey c = cellOf(q, cell_m_);
    const int rings = static_cast<int>(std::ceil(max_m / cell_m_)) + 1;
    int best = -1;
    double best_d2 = max_m * max_m;
    for (int ring = 0; ring <= rings; ++ring) {
      // Every point in ring `ring` lies at least (ring - 1) cells from q.
      const double reach = (ring - 1) * cell_m_;
      if (best >= 0 && reach > 0.0 && reach * reach > best_d2) break;
      forRing(c, ring, [&](int i) {
        const double d2 = (points_[i] - q).squaredNorm();
        if (d2 < best_d2 || (d2 == best_d2 && best >= 0 && i < best)) {
          best_d2 = d2;
          best = i;
        }
      });
    }
    return best;
  }

 private:
  template <typename F>
  void forRing(const CellKey& c, int ring, F f) const {
    CellKey k;
    for (int dx = -ring; dx <= ring; ++dx)
      for (int dy = -ring; dy <= ring; ++dy)
        for (int dz = -ring; dz <= ring; ++dz) {
          if (std::max({std::abs(dx), std::abs(dy), std::abs(dz)}) != ring) continue;
          k.x = c.x + dx;
          k.y = c.y + dy;
          k.z = c.z + dz;
          auto it = cells_.find(k);
          if (it == cells_.end()) continue;
          for (int j = start_[it->second]; j < start_[it->second + 1]; ++j) f(order_[j]);
        }
  }

  const std::vector<Eigen::Vector3d>& points_;
  double cell_m_;
  std::unordered_map<CellKey, int, CellKeyHash> cells_;
  std::vector<int> start_;
  std::vector<int> order_;
};

/// The valid surfels in double precision (world frame).
struct SurfelCloud {
  std::vector<Eigen::Vector3d> p_W;
  std::vector<Eigen::Vector3d> n_W;
  std::vector<double> weight;
};

SurfelCloud validSurfels(const std::vector<surfel::Surfel>& surfels,
                         const TargetSurfaceExtractor::Config& config, std::size_t* valid) {
  *valid = 0;
  SurfelCloud cloud;
  cloud.p_W.reserve(surfels.size());
  cloud.n_W.reserve(surfels.size());
  cloud.weight.reserve(surfels.size());
  for (const surfel::Surfel& s : surfels) {
    const Eigen::Vector3d p = s.p_W.cast<double>();
    const Eigen::Vector3d n = s.n_W.cast<double>();
    if (!p.allFinite() || !n.allFinite() || !std::isfinite(s.weight) || s.weight < 0.f) continue;
    if (p.cwiseAbs().maxCoeff() > kMaxCoordinate_m || !(n.norm() > 1e-6)) continue;
    ++*valid;
    if (!inBox(p, config.box_min_W, config.box_max_W, kBoxMargin_m)) continue;
    cloud.p_W.push_back(p);
    cloud.n_W.push_back(n.normalized());
    cloud.weight.push_back(s.weight);
  }
  return cloud;
}

/// The Poisson octree depth: the smallest whose finest cell is <= cell_m, in [5, max_depth].
int poissonDepth(const std::vector<Eigen::Vector3d>& points, double scale, double cell_m,
                 int max_depth) {
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::max());
  Eigen::Vector3d hi = -lo;
  for (const Eigen::Vector3d& p : points) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  const double extent = std::max((hi - lo).maxCoeff(), 1e-3);
  const int depth = static_cast<int>(std::ceil(std::log2(scale * extent / cell_m)));
  return std::min(std::max(depth, 5), max_depth);
}

/// The clusters X_i: seeded region growing over the sample grid (see the header).
class Clusterer {
 public:
  Clusterer(const TargetSurfaceExtractor::Config& config, const std::vector<Eigen::Vector3d>& p,
            const std::vector<Eigen::Vector3d>& n, const std::vector<double>& confidence)
      : config_(config),
        p_(p),
        n_(n),
        link_m_(kLinkSpacings * config.sample_spacing_m),
        grid_(p, link_m_) {
    low_.resize(p.size());
    for (std::size_t i = 0; i < p.size(); ++i)
      low_[i] = confidence[i] < config.confidence_threshold;
    cos_max_ = std::cos(config.cluster_normal_deg * M_PI / 180.0);
  }

  /// Cluster index per point (-1: in a dropped cluster); clusters numbered in seed order.
  std::vector<int> run(int* clusters) {
    label_.assign(p_.size(), kFree);
    int next = 0;
    std::deque<int> seeds;
    for (std::size_t s = 0; s < p_.size(); ++s) {
      seeds.push_back(static_cast<int>(s));
      while (!seeds.empty()) {
        const int seed = seeds.front();
        seeds.pop_front();
        if (label_[seed] != kFree) continue;
        std::vector<int> members = grow(seed);
        std::vector<int> returned = shrink(&members);
        for (int i : returned) seeds.push_back(i);
        const bool keep = static_cast<int>(members.size()) >= config_.min_cluster_points;
        for (int i : members) label_[i] = keep ? next : kDropped;
        if (keep) ++next;
      }
    }
    *clusters = next;
    for (int& l : label_)
      if (l == kDropped) l = -1;
    return label_;
  }

 private:
  static constexpr int kFree = -2, kDropped = -3, kGrowing = -4;
  /// Neighbours are points at most this many sample spacings apart: the averages of adjacent
  /// sample cells on one surface lie about 1-1.4 spacings apart.
  static constexpr double kLinkSpacings = 1.75;

  std::vector<int> grow(int seed) {
    std::vector<int> members{seed};
    label_[seed] = kGrowing;
    const double r2 = config_.cluster_radius_m * config_.cluster_radius_m;
    for (std::size_t head = 0; head < members.size(); ++head) {
      grid_.forEachWithin(p_[members[head]], link_m_, [&](int q) {
        if (label_[q] != kFree || low_[q] != low_[seed]) return;
        if ((p_[q] - p_[seed]).squaredNorm() > r2 || n_[q].dot(n_[seed]) < cos_max_) return;
        label_[q] = kGrowing;
        members.push_back(q);
      });
    }
    return members;
  }

  /// Returns to the pool (and removes from *members) the points farther than the cluster
  /// radius from the cluster mean, until none is; the seed-bounded growth leaves a few at
  /// the rim of a lopsided patch.
  std::vector<int> shrink(std::vector<int>* members) {
    std::vector<int> returned;
    const double r2 = config_.cluster_radius_m * config_.cluster_radius_m;
    for (;;) {
      Eigen::Vector3d mean = Eigen::Vector3d::Zero();
      for (int i : *members) mean += p_[i];
      mean /= static_cast<double>(members->size());
      const auto far = std::stable_partition(members->begin(), members->end(), [&](int i) {
        return (p_[i] - mean).squaredNorm() <= r2;
      });
      if (far == members->end()) break;
      for (auto it = far; it != members->end(); ++it) {
        label_[*it] = kFree;
        returned.push_back(*it);
      }
      members->erase(far, members->end());
    }
    return returned;
  }

  const TargetSurfaceExtractor::Config& config_;
  const std::vector<Eigen::Vector3d>& p_;
  const std::vector<Eigen::Vector3d>& n_;
  double link_m_;
  PointGrid grid_;
  std::vector<bool> low_;
  std::vector<int> label_;
  double cos_max_ = 0.0;
};

}  // namespace

bool TargetSurfaceExtractor::Config::isValid(std::string* why) const {
  auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  if (!box_min_W.allFinite() || !box_max_W.allFinite() ||
      !(box_min_W.array() < box_max_W.array()).all())
    return common::invalid(why, "box_min_W must be finite and below box_max_W on every axis");
  if (!positive(downsample_voxel_m)) return common::invalid(why, "downsample_voxel_m must be > 0");
  if (!positive(poisson_cell_m)) return common::invalid(why, "poisson_cell_m must be > 0");
  if (max_poisson_depth < 5 || max_poisson_depth > 12)
    return common::invalid(why, "max_poisson_depth must be in [5, 12]");
  if (!(std::isfinite(poisson_point_weight) && poisson_point_weight >= 0.0))
    return common::invalid(why, "poisson_point_weight must be >= 0");
  if (!(poisson_samples_per_node >= 1.0 && poisson_samples_per_node <= 100.0))
    return common::invalid(why, "poisson_samples_per_node must be in [1, 100]");
  if (!positive(trim_distance_m)) return common::invalid(why, "trim_distance_m must be > 0");
  if (!(sample_spacing_m >= 0.01 && std::isfinite(sample_spacing_m)))
    return common::invalid(why, "sample_spacing_m must be >= 0.01");
  if (!(neighbour_radius_m >= 0.01 && std::isfinite(neighbour_radius_m)))
    return common::invalid(why, "neighbour_radius_m must be >= 0.01");
  if (!positive(cluster_radius_m)) return common::invalid(why, "cluster_radius_m must be > 0");
  if (!(cluster_normal_deg > 0.0 && cluster_normal_deg <= 180.0))
    return common::invalid(why, "cluster_normal_deg must be in (0, 180]");
  if (min_cluster_points < 1) return common::invalid(why, "min_cluster_points must be >= 1");
  if (!(std::isfinite(confidence_threshold) && confidence_threshold >= 0.0))
    return common::invalid(why, "confidence_threshold must be >= 0");
  if (min_surfels < 10) return common::invalid(why, "min_surfels must be >= 10");
  if (poisson_tiles < 1 || poisson_tiles > 16)
    return common::invalid(why, "poisson_tiles must be in [1, 16]");
  return true;
}

TargetSurfaceExtractor::TargetSurfaceExtractor(const Config& config) : config_(config) {
  std::string why;
  if (!config_.isValid(&why)) throw std::invalid_argument("TargetSurfaceExtractor::Config: " + why);
}

namespace {

/// The stages of extract(), each reading and writing the result it builds.
class Extraction {
 public:
  Extraction(const TargetSurfaceExtractor::Config& config, TargetSurfaceExtractor::Result* r)
      : config_(config), r_(*r) {}

  bool run(const std::vector<surfel::Surfel>& surfels) {
    r_.surfels_in = surfels.size();
    if (!downsample(surfels)) return false;
    if (!poisson()) return false;
    sample();
    score();
    cluster();
    return true;
  }

 private:
  template <typename Stage>
  double timed(Stage stage) {
    const Clock::time_point t0 = Clock::now();
    stage();
    return secondsSince(t0);
  }

  bool fail(const std::string& message) {
    r_.ok = false;
    r_.message = message;
    return false;
  }

  /// Valid surfels, and their averages per voxel and facing direction (Poisson's input).
  bool downsample(const std::vector<surfel::Surfel>& surfels) {
    r_.timing.downsample_s = timed([&] {
      surfels_ = validSurfels(surfels, config_, &r_.surfels_valid);
      CellAverager averager(config_.downsample_voxel_m);
      for (std::size_t i = 0; i < surfels_.p_W.size(); ++i)
        averager.add(surfels_.p_W[i], surfels_.n_W[i]);
      averager.result(0.3, &input_p_, &input_n_);
    });
    r_.surfels_used = input_p_.size();
    if (static_cast<int>(surfels_.p_W.size()) < config_.min_surfels) {
      std::ostringstream m;
      m << "fewer than min_surfels = " << config_.min_surfels << " valid surfels in the box ("
        << surfels_.p_W.size() << " of " << r_.surfels_in << ", " << r_.surfels_valid << " valid)";
      return fail(m.str());
    }
    if (input_p_.size() < 10) return fail("fewer than 10 oriented points after downsampling");
    return true;
  }

  /// One slab of the tentative surface: the mesh of the points within [lo, hi] (along the
  /// slab axis) and the overlap beyond; its triangles with centroids in [lo, hi) are used.
  struct Tile {
    double lo = -std::numeric_limits<double>::infinity();
    double hi = std::numeric_limits<double>::infinity();
    common::PlyData mesh;
    int depth = 0;
    bool ok = false;
    std::string why;
  };

  /// The tentative surface F-bar: screened Poisson per slab, trimmed to the data.
  bool poisson() {
    r_.timing.poisson_s = timed([&] {
      Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::max());
      Eigen::Vector3d hi = -lo;
      for (const Eigen::Vector3d& p : input_p_) {
        lo = lo.cwiseMin(p);
        hi = hi.cwiseMax(p);
      }
      axis_ = (hi.x() - lo.x()) >= (hi.y() - lo.y()) ? 0 : 1;
      const int n = config_.poisson_tiles;
      tiles_.assign(n, Tile());
      const double width = (hi[axis_] - lo[axis_]) / n;
      for (int k = 1; k < n; ++k) tiles_[k - 1].hi = tiles_[k].lo = lo[axis_] + k * width;
      for (Tile& tile : tiles_) meshTile(&tile);  // serially: PCL's Poisson is not thread-safe
    });
    std::string why;
    for (const Tile& t : tiles_) {
      if (!t.ok) {
        if (why.empty()) why = t.why;
        continue;
      }
      r_.mesh_vertices += t.mesh.positions.size();
      r_.poisson_depth = std::max(r_.poisson_depth, t.depth);
    }
    if (r_.mesh_vertices == 0) return fail(why);
    return true;
  }

  /// Meshes one tile.
  void meshTile(Tile* tile) const {
    try {
      const double overlap = config_.trim_distance_m + 2.0 * config_.poisson_cell_m;
      std::vector<Eigen::Vector3f> points, normals;
      std::vector<Eigen::Vector3d> kept;
      for (std::size_t i = 0; i < input_p_.size(); ++i) {
        const double a = input_p_[i][axis_];
        if (a < tile->lo - overlap || a > tile->hi + overlap) continue;
        points.push_back(input_p_[i].cast<float>());
        normals.push_back(input_n_[i].cast<float>());
        kept.push_back(input_p_[i]);
      }
      if (points.size() < 10) {
        tile->why = "poisson: fewer than 10 oriented points";
        return;
      }
      eval::PoissonMesher::Config pc;
      tile->depth = poissonDepth(kept, pc.scale, config_.poisson_cell_m, config_.max_poisson_depth);
      pc.depth = tile->depth;
      pc.point_weight = static_cast<float>(config_.poisson_point_weight);
      pc.samples_per_node = static_cast<float>(config_.poisson_samples_per_node);
      pc.trim_distance_m = config_.trim_distance_m;
      tile->ok = eval::PoissonMesher(pc).mesh(points, normals, &tile->mesh, &tile->why);
    } catch (const std::exception& e) {
      tile->ok = false;
      tile->why = std::string("poisson: ") + e.what();
    }
  }

  /// The surface points X: each triangle sampled on a barycentric grid finer than the
  /// spacing, the samples averaged per sample cell and facing direction.
  void sample() {
    r_.timing.sampling_s = timed([&] {
      const double spacing = config_.sample_spacing_m;
      CellAverager averager(spacing);
      for (const Tile& tile : tiles_) {
        if (tile.ok) sampleMesh(tile, &averager);
      }
      averager.result(0.3, &r_.points_W, &r_.normals_W);
      std::size_t kept = 0;
      for (std::size_t i = 0; i < r_.points_W.size(); ++i) {
        if (!inBox(r_.points_W[i], config_.box_min_W, config_.box_max_W, 0.0)) continue;
        r_.points_W[kept] = r_.points_W[i];
        r_.normals_W[kept++] = r_.normals_W[i];
      }
      r_.points_W.resize(kept);
      r_.normals_W.resize(kept);
    });
    r_.surface_points = r_.points_W.size();
  }

  void sampleMesh(const Tile& tile, CellAverager* averager) const {
    const double spacing = config_.sample_spacing_m;
    const common::PlyData& mesh = tile.mesh;
    for (const auto& tri : mesh.triangles) {
      const Eigen::Vector3d a = mesh.positions[tri[0]].cast<double>();
      const Eigen::Vector3d b = mesh.positions[tri[1]].cast<double>();
      const Eigen::Vector3d c = mesh.positions[tri[2]].cast<double>();
      const double centre = (a[axis_] + b[axis_] + c[axis_]) / 3.0;
      if (centre < tile.lo || centre >= tile.hi) continue;
      const Eigen::Vector3d area = (b - a).cross(c - a);
      const double len = area.norm();
      if (!(len > 0.0)) continue;
      const Eigen::Vector3d n = area / len;
      const double edge = std::max({(b - a).norm(), (c - b).norm(), (a - c).norm()});
      const int k = std::max(1, static_cast<int>(std::ceil(2.0 * edge / spacing)));
      for (int i = 0; i <= k; ++i)
        for (int j = 0; i + j <= k; ++j)
          averager->add(
              a + (b - a) * (static_cast<double>(i) / k) + (c - a) * (static_cast<double>(j) / k),
              n);
    }
  }

  /// Each point's confidence (mean weight of the surfels within neighbour_radius_m, 0 if
  /// none) and its outward normal (the mesh normal turned to the side of those surfels'
  /// mean normal, or of the nearest surfel's where none is that near).
  void score() {
    r_.timing.confidence_s = timed([&] {
      const double r = config_.neighbour_radius_m;
      PointGrid grid(surfels_.p_W, r);
      const double reach = config_.trim_distance_m + config_.downsample_voxel_m * std::sqrt(3.0) +
                           config_.sample_spacing_m;
      r_.point_confidence.assign(r_.points_W.size(), 0.0);
      for (std::size_t i = 0; i < r_.points_W.size(); ++i) {
        double sum_w = 0.0;
        int count = 0;
        Eigen::Vector3d sum_n = Eigen::Vector3d::Zero();
        grid.forEachWithin(r_.points_W[i], r, [&](int s) {
          sum_w += surfels_.weight[s];
          sum_n += surfels_.n_W[s];
          ++count;
        });
        if (count > 0) r_.point_confidence[i] = sum_w / count;
        if (count == 0 || !(sum_n.norm() > 1e-6)) {
          const int s = grid.nearest(r_.points_W[i], reach);
          if (s >= 0) sum_n = surfels_.n_W[s];
        }
        if (sum_n.dot(r_.normals_W[i]) < 0.0) r_.normals_W[i] = -r_.normals_W[i];
      }
    });
  }

  /// The clusters X_i, their summaries and the targets.
  void cluster() {
    r_.timing.clustering_s = timed([&] {
      int count = 0;
      Clusterer clusterer(config_, r_.points_W, r_.normals_W, r_.point_confidence);
      r_.point_cluster = clusterer.run(&count);
      summarise(count);
    });
    r_.ok = true;
    std::ostringstream m;
    m << r_.clusters.size() << " clusters, " << r_.targets.size() << " targets";
    r_.message = m.str();
  }

  void summarise(int count) {
    r_.clusters.assign(count, TargetSurface());
    std::vector<Eigen::Vector3d> sum_n(count, Eigen::Vector3d::Zero());
    for (std::size_t i = 0; i < r_.points_W.size(); ++i) {
      const int c = r_.point_cluster[i];
      if (c < 0) continue;
      TargetSurface& t = r_.clusters[c];
      t.mean_W += r_.points_W[i];
      sum_n[c] += r_.normals_W[i];
      t.confidence += r_.point_confidence[i];
      ++t.points;
    }
    for (int c = 0; c < count; ++c) {
      TargetSurface& t = r_.clusters[c];
      t.mean_W /= static_cast<double>(t.points);
      t.confidence /= static_cast<double>(t.points);
      if (sum_n[c].norm() > 1e-9) t.normal_W = sum_n[c].normalized();
    }
    for (std::size_t i = 0; i < r_.points_W.size(); ++i) {
      const int c = r_.point_cluster[i];
      if (c >= 0)
        r_.clusters[c].radius_m =
            std::max(r_.clusters[c].radius_m, (r_.points_W[i] - r_.clusters[c].mean_W).norm());
    }
    for (int c = 0; c < count; ++c)
      if (r_.clusters[c].confidence < config_.confidence_threshold) r_.targets.push_back(c);
    std::stable_sort(r_.targets.begin(), r_.targets.end(), [&](int a, int b) {
      return r_.clusters[a].confidence < r_.clusters[b].confidence;
    });
  }

  const TargetSurfaceExtractor::Config& config_;
  TargetSurfaceExtractor::Result& r_;
  SurfelCloud surfels_;
  std::vector<Eigen::Vector3d> input_p_, input_n_;
  std::vector<Tile> tiles_;
  int axis_ = 0;
};

}  // namespace

TargetSurfaceExtractor::Result TargetSurfaceExtractor::extract(
    const std::vector<surfel::Surfel>& surfels) const {
  Result result;
  const Clock::time_point t0 = Clock::now();
  try {
    Extraction(config_, &result).run(surfels);
  } catch (const std::exception& e) {  // e.g. std::bad_alloc inside PCL: bad data, no crash
    result = Result();
    result.surfels_in = surfels.size();
    result.message = std::string("target surface extraction failed: ") + e.what();
  }
  result.timing.total_s = secondsSince(t0);
  return result;
}

}  // namespace planning
}  // namespace active_mvs
