#include "active_mvs/volumetric/volumetric_map.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <unordered_map>
#include <unordered_set>

#include <octomap/OcTree.h>
#include <opencv2/imgproc.hpp>

#include "active_mvs/common/atomic_file.h"
#include "active_mvs/common/validation.h"
#include "active_mvs/volumetric/box_grid.h"

namespace active_mvs {
namespace volumetric {

namespace {

// OctoMap's leaf key of a coordinate: floor(x / res) + 2^15 (OcTreeBaseImpl::coordToKey, a
// tree of 16 levels); Impl's constructor checks it against OctoMap's own coordToKey, so that
// the grid's keys, the ray traversal's and the tree's are the same. The map computes its
// keys itself rather than through coordToKey / coordToKeyChecked: OctoMap's keys are
// uint16_t (wrapping outside the tree), while the traversal and the range checks need
// signed keys that may lie beyond it, and Config::isValid needs the key range before there
// is a tree.
constexpr int kKeyBase = 32768;
constexpr int kMaxKey = 2 * kKeyBase - 1;

// Grid cell byte: bits 0-1 the state, bit 2 frontier, bit 3 a scratch mark.
constexpr std::uint8_t kStateMask = 0x3;
constexpr std::uint8_t kFrontierBit = 0x4;
constexpr std::uint8_t kMarkBit = 0x8;
constexpr std::uint8_t kConfirmedBit = 0x10;  // occupancy >= ray_block_probability

// Local ray buffer flags.
constexpr std::uint8_t kRayFree = 0x1;
constexpr std::uint8_t kRayHit = 0x2;
constexpr std::uint8_t kRayEnd = 0x4;

// Coarse (2x2x2) cell flags of the re-initialisation.
constexpr std::uint8_t kCoarseOccupied = 0x1;
constexpr std::uint8_t kCoarseFree = 0x2;

// Upper bounds that keep the buffers reasonable.
constexpr double kMaxGridCells = 512.0 * 1024.0 * 1024.0;
constexpr double kMaxRayBufferCells = 256.0 * 1024.0 * 1024.0;

using Key = Eigen::Vector3i;

double msSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

// Cell index of coordinate x in a grid of cells of size_m whose index base is at 0.
inline int cellIndex(double x, double inv_size, int base) {
  return static_cast<int>(std::floor(x * inv_size)) + base;
}

inline Key keyOf(const Eigen::Vector3d& p, double inv_size, int base) {
  return Key(cellIndex(p.x(), inv_size, base), cellIndex(p.y(), inv_size, base),
             cellIndex(p.z(), inv_size, base));
}

inline bool keyInTree(const Key& k) {
  return (k.array() >= 0).all() && (k.array() <= kMaxKey).all();
}

// Voxel traversal (Amanatides & Woo 1987) of the segment a -> b through cells of size_m
// (cell c spans [(c - base) size, (c - base + 1) size)): calls visit(cell) for every cell
// from a's up to, not including, b's; stops early (returning false) when visit returns
// false.
template <typename Visit>
bool traverse(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double size_m, int base,
              Visit&& visit) {
  const double inv = 1.0 / size_m;
  Key cur = keyOf(a, inv, base);
  const Key end = keyOf(b, inv, base);
  if (cur == end) return true;
  Eigen::Vector3d dir = b - a;
  const double length = dir.norm();
  dir /= length;
  int step[3];
  double t_max[3], t_delta[3];
  for (int i = 0; i < 3; ++i) {
    if (dir[i] > 0.0) {
      step[i] = 1;
    } else if (dir[i] < 0.0) {
      step[i] = -1;
    } else {
      step[i] = 0;
    }
    if (step[i] != 0) {
      const double border = (cur[i] - base + (step[i] > 0 ? 1 : 0)) * size_m;
      t_max[i] = (border - a[i]) / dir[i];
      t_delta[i] = size_m / std::abs(dir[i]);
    } else {
      t_max[i] = std::numeric_limits<double>::infinity();
      t_delta[i] = std::numeric_limits<double>::infinity();
    }
  }
  // At most one step per cell boundary crossed, plus slack for rounding.
  const int max_steps = (end - cur).cwiseAbs().sum() + 3;
  for (int n = 0; n < max_steps; ++n) {
    if (!visit(cur)) return false;
    int dim = 0;
    if (t_max[1] < t_max[dim]) dim = 1;
    if (t_max[2] < t_max[dim]) dim = 2;
    if (t_max[dim] > length) break;  // rounding: b's cell reached within its border
    cur[dim] += step[dim];
    t_max[dim] += t_delta[dim];
    if (cur == end) break;
  }
  return true;
}

// Checks OctoMap binary data (OccupancyOcTreeBase::writeBinaryData) before it reaches
// readBinaryData, which trusts its input (no depth limit, no end-of-stream check): per inner
// node two bytes hold 2 bits per child (00 none, 01 occupied leaf, 10 free leaf, 11 inner,
// described next, depth first). Valid when inner nodes stop above the leaf depth 16 and the
// data ends exactly after the root's subtree.
bool validOctreeData(const std::string& data, std::string* why) {
  std::size_t pos = 0;
  // Explicit stack of (depth of the node, children still to describe).
  struct Frame {
    int depth;
    int pending;
  };
  std::vector<Frame> stack;
  auto readNode = [&](int depth) {
    if (pos + 2 > data.size()) {
      *why = "truncated octree data";
      return false;
    }
    const auto a = static_cast<unsigned char>(data[pos]);
    const auto b = static_cast<unsigned char>(data[pos + 1]);
    pos += 2;
    int inner = 0;
    for (int i = 0; i < 4; ++i) {
      inner += ((a >> (2 * i)) & 0x3) == 0x3;
      inner += ((b >> (2 * i)) & 0x3) == 0x3;
    }
    if (inner > 0 && depth + 1 >= 16) {
      *why = "corrupt octree data (inner node below the leaf depth)";
      return false;
    }
    stack.push_back({depth, inner});
    return true;
  };
  if (!readNode(0)) return false;
  while (!stack.empty()) {
    if (stack.back().pending == 0) {
      stack.pop_back();
      continue;
    }
    --stack.back().pending;
    if (!readNode(stack.back().depth + 1)) return false;
  }
  if (pos != data.size()) {
    *why = "trailing bytes after the octree data";
    return false;
  }
  return true;
}

}  // namespace

const char* toString(VoxelState state) {
  switch (state) {
    case VoxelState::kUnknown:
      return "unknown";
    case VoxelState::kFree:
      return "free";
    case VoxelState::kOccupied:
      return "occupied";
  }
  return "?";
}

bool BoundingBox::isValid(std::string* why) const {
  if (min_W.array().isNaN().all() && max_W.array().isNaN().all())
    return common::invalid(why, "bbox is not set (no corner given)");
  if (!min_W.allFinite() || !max_W.allFinite())
    return common::invalid(why, "bbox corners must be finite");
  if (!(min_W.array() < max_W.array()).all())
    return common::invalid(why, "bbox min must be < max on every axis");
  return true;
}

bool VolumetricMap::Config::isValid(std::string* why) const {
  if (!(resolution_m > 0.0) || !std::isfinite(resolution_m)) {
    return common::invalid(why, "resolution_m must be > 0");
  }
  if (!(prob_hit > 0.5 && prob_hit < 1.0))
    return common::invalid(why, "prob_hit must be in (0.5, 1)");
  if (!(prob_miss > 0.0 && prob_miss < 0.5))
    return common::invalid(why, "prob_miss must be in (0, 0.5)");
  if (!(clamping_min > 0.0 && clamping_min < occupancy_threshold)) {
    return common::invalid(why, "clamping_min must be in (0, occupancy_threshold)");
  }
  if (!(clamping_max > occupancy_threshold && clamping_max < 1.0)) {
    return common::invalid(why, "clamping_max must be in (occupancy_threshold, 1)");
  }
  if (!(occupancy_threshold > 0.0 && occupancy_threshold < 1.0)) {
    return common::invalid(why, "occupancy_threshold must be in (0, 1)");
  }
  if (!(max_range_m > 0.0) || !std::isfinite(max_range_m))
    return common::invalid(why, "max_range_m must be > 0");
  std::string box_why;
  if (!bbox.isValid(&box_why)) return common::invalid(why, box_why);
  if (pixel_stride < 1) return common::invalid(why, "pixel_stride must be >= 1");
  if (!(free_no_depth_range_m >= 0.0 && free_no_depth_range_m <= max_range_m)) {
    return common::invalid(why, "free_no_depth_range_m must be in [0, max_range_m]");
  }
  if (!(free_fill_radius_deg >= 0.0 && free_fill_radius_deg <= 10.0)) {
    return common::invalid(why, "free_fill_radius_deg must be in [0, 10]");
  }
  if (!(free_fill_margin_m >= 0.0) || !std::isfinite(free_fill_margin_m)) {
    return common::invalid(why, "free_fill_margin_m must be >= 0");
  }
  if (!(ray_block_probability == 0.0 ||
        (ray_block_probability > occupancy_threshold && ray_block_probability < 1.0))) {
    return common::invalid(why,
                           "ray_block_probability must be 0 (off) or in (occupancy_threshold, 1)");
  }
  if (!(ray_block_margin_m >= 0.0) || !std::isfinite(ray_block_margin_m)) {
    return common::invalid(why, "ray_block_margin_m must be >= 0");
  }
  if (!(body_radius_m >= 0.0 && body_radius_m <= 2.0)) {
    return common::invalid(why, "body_radius_m must be in [0, 2]");
  }
  if (!(max_cluster_extent_m > 0.0) || !std::isfinite(max_cluster_extent_m)) {
    return common::invalid(why, "max_cluster_extent_m must be > 0");
  }
  if (min_cluster_voxels < 1) return common::invalid(why, "min_cluster_voxels must be >= 1");
  const Eigen::Vector3d cells = (bbox.max_W - bbox.min_W) / resolution_m + Eigen::Vector3d::Ones();
  if (cells.prod() > kMaxGridCells) {
    return common::invalid(why, "bbox / resolution_m gives more than 512 M box voxels");
  }
  // Keys must stay inside OctoMap's 16-bit key range.
  const double limit = (kKeyBase - 2) * resolution_m;
  if (bbox.min_W.cwiseAbs().maxCoeff() >= limit || bbox.max_W.cwiseAbs().maxCoeff() >= limit) {
    return common::invalid(why, "bbox exceeds the octree's extent (2^15 voxels from the origin)");
  }
  const double side = 2.0 * std::ceil(max_range_m / resolution_m) + 5.0;
  if (side * side * side > kMaxRayBufferCells) {
    return common::invalid(why,
                           "max_range_m / resolution_m too large (ray buffer over 256 M voxels)");
  }
  return true;
}

struct VolumetricMap::Impl {
  Config config;
  double res = 0.2;
  double inv_res = 5.0;
  std::unique_ptr<octomap::OcTree> tree;

  // Dense state grid over the box's keys.
  BoxGrid box;
  std::vector<std::uint8_t> grid;
  std::array<std::size_t, 3> counts{};  // by state
  std::size_t num_frontiers = 0;

  // Local ray buffer: a cube of 2 ray_half + 1 voxels a side centred on the camera's voxel.
  int ray_half = 0;
  std::vector<std::uint8_t> ray_buf;
  float block_logodds = 0.f;  // ray_block_probability as log-odds (0: off)
  double block_margin2 = 0.0;

  explicit Impl(const Config& c) : config(c) {
    std::string why;
    if (!c.isValid(&why)) throw std::invalid_argument("VolumetricMap::Config: " + why);
    res = c.resolution_m;
    inv_res = 1.0 / res;
    tree = newTree();
    const octomap::OcTreeKey origin = tree->coordToKey(octomap::point3d(0.f, 0.f, 0.f));
    const octomap::OcTreeKey below = tree->coordToKey(octomap::point3d(-0.5f * res, 0.f, 0.f));
    if (origin[0] != kKeyBase || origin[2] != kKeyBase || below[0] != kKeyBase - 1)
      throw std::logic_error("VolumetricMap: OctoMap's key layout is not floor(x / res) + " +
                             std::to_string(kKeyBase));
    // The box's last voxel: the one just below its max corner.
    const Eigen::Vector3d top = c.bbox.max_W / res - Eigen::Vector3d::Constant(1e-9);
    box = BoxGrid(keyOf(c.bbox.min_W, inv_res, kKeyBase),
                  Key(static_cast<int>(std::floor(top.x())) + kKeyBase,
                      static_cast<int>(std::floor(top.y())) + kKeyBase,
                      static_cast<int>(std::floor(top.z())) + kKeyBase));
    grid.assign(box.size(), 0);
    counts = {grid.size(), 0, 0};
    ray_half = static_cast<int>(std::ceil(c.max_range_m / res)) + 2;
    if (c.ray_block_probability > 0.0) block_logodds = octomap::logodds(c.ray_block_probability);
    block_margin2 = c.ray_block_margin_m * c.ray_block_margin_m;
  }

  std::unique_ptr<octomap::OcTree> newTree() const {
    auto t = std::make_unique<octomap::OcTree>(res);
    t->setProbHit(config.prob_hit);
    t->setProbMiss(config.prob_miss);
    t->setClampingThresMin(config.clamping_min);
    t->setClampingThresMax(config.clamping_max);
    t->setOccupancyThres(config.occupancy_threshold);
    return t;
  }

  Eigen::Vector3d centre(const Key& k) const {
    return (k.cast<double>() - Eigen::Vector3d::Constant(kKeyBase - 0.5)) * res;
  }
  static octomap::OcTreeKey octKey(const Key& k) {
    return octomap::OcTreeKey(static_cast<octomap::key_type>(k.x()),
                              static_cast<octomap::key_type>(k.y()),
                              static_cast<octomap::key_type>(k.z()));
  }

  /// True if p_W lies inside the octree's extent (16-bit keys around the origin).
  bool inExtent(const Eigen::Vector3d& p_W) const {
    return p_W.allFinite() && p_W.cwiseAbs().maxCoeff() < (kKeyBase - 1) * res;
  }

  VoxelState treeState(const Key& k) const {
    if (!keyInTree(k)) return VoxelState::kUnknown;
    const octomap::OcTreeNode* n = tree->search(octKey(k));
    if (n == nullptr) return VoxelState::kUnknown;
    return tree->isNodeOccupied(n) ? VoxelState::kOccupied : VoxelState::kFree;
  }
  VoxelState stateOf(const Key& k) const {
    if (box.contains(k)) return static_cast<VoxelState>(grid[box.index(k)] & kStateMask);
    return treeState(k);
  }
  VoxelState nodeState(const octomap::OcTreeNode* n) const {
    if (n == nullptr) return VoxelState::kUnknown;
    return tree->isNodeOccupied(n) ? VoxelState::kOccupied : VoxelState::kFree;
  }

  // Writes the state of a box voxel; records it in *changed when it changed.
  void setGridState(std::size_t idx, VoxelState s, std::vector<std::size_t>* changed) {
    std::uint8_t& g = grid[idx];
    const auto old = static_cast<std::uint8_t>(g & kStateMask);
    const auto now = static_cast<std::uint8_t>(s);
    if (old == now) return;
    --counts[old];
    ++counts[now];
    g = static_cast<std::uint8_t>((g & ~kStateMask) | now);
    if (changed) changed->push_back(idx);
  }

  void updateVoxel(const Key& k, bool hit, std::vector<std::size_t>* changed) {
    const octomap::OcTreeNode* n = tree->updateNode(octKey(k), hit, false);
    if (box.contains(k)) mirrorNode(box.index(k), n, changed);
  }

  // Writes box voxel idx's state and confirmed bit from its octree node n.
  void mirrorNode(std::size_t idx, const octomap::OcTreeNode* n,
                  std::vector<std::size_t>* changed) {
    setGridState(idx, nodeState(n), changed);
    setConfirmed(idx, n);
  }

  // Sets the voxels whose centres lie within config.body_radius_m of o_W free with the
  // clamping minimum's log-odds (the vehicle's own body); records changed box voxels.
  void freeBody(const Eigen::Vector3d& o_W, std::vector<std::size_t>* changed) {
    const double radius = config.body_radius_m;
    if (radius <= 0.0) return;
    const float free_logodds = octomap::logodds(config.clamping_min);
    const Key c = keyOf(o_W, inv_res, kKeyBase);
    const int r = static_cast<int>(std::ceil(radius * inv_res));
    for (int dz = -r; dz <= r; ++dz) {
      for (int dy = -r; dy <= r; ++dy) {
        for (int dx = -r; dx <= r; ++dx) {
          const Key k = c + Key(dx, dy, dz);
          if (!keyInTree(k) || (centre(k) - o_W).norm() > radius) continue;
          const octomap::OcTreeNode* n = tree->setNodeValue(octKey(k), free_logodds, false);
          if (box.contains(k)) mirrorNode(box.index(k), n, changed);
        }
      }
    }
  }

  // The confirmed bit of box voxel idx from its octree node (ray_block_probability).
  void setConfirmed(std::size_t idx, const octomap::OcTreeNode* n) {
    const bool c = block_logodds > 0.f && n != nullptr && n->getLogOdds() >= block_logodds;
    std::uint8_t& g = grid[idx];
    g = static_cast<std::uint8_t>(c ? (g | kConfirmedBit) : (g & ~kConfirmedBit));
  }
  // Ray casting: a ray ending at end_W stops at key k (a confirmed box voxel farther than
  // ray_block_margin_m from the end).
  bool blocksRay(const Key& k, const Eigen::Vector3d& end_W) const {
    if (!box.contains(k) || !(grid[box.index(k)] & kConfirmedBit)) return false;
    return (centre(k) - end_W).squaredNorm() > block_margin2;
  }

  bool isFrontier(std::size_t idx, const Key& k) const {
    if ((grid[idx] & kStateMask) != static_cast<std::uint8_t>(VoxelState::kFree)) return false;
    return box.anyFaceNeighbour(idx, k, [&](std::size_t j) { return (grid[j] & kStateMask) == 0; });
  }

  void setFrontier(std::size_t idx, bool f) {
    std::uint8_t& g = grid[idx];
    const bool was = (g & kFrontierBit) != 0;
    if (was == f) return;
    if (f) {
      g |= kFrontierBit;
      ++num_frontiers;
    } else {
      g &= static_cast<std::uint8_t>(~kFrontierBit);
      --num_frontiers;
    }
  }

  // Re-evaluates the frontier flag of the changed voxels and their 6-neighbours.
  void updateFrontiers(const std::vector<std::size_t>& changed) {
    std::vector<std::size_t> cand;
    cand.reserve(changed.size() * 3);
    auto add = [&](std::size_t j) {
      if (grid[j] & kMarkBit) return;
      grid[j] |= kMarkBit;
      cand.push_back(j);
    };
    for (std::size_t idx : changed) {
      add(idx);
      box.forEachFaceNeighbour(idx, box.key(idx), add);
    }
    for (std::size_t j : cand) {
      grid[j] &= static_cast<std::uint8_t>(~kMarkBit);
      setFrontier(j, isFrontier(j, box.key(j)));
    }
  }

  void recomputeFrontiers() {
    num_frontiers = 0;
    std::size_t idx = 0;
    for (int z = box.min().z(); z <= box.max().z(); ++z) {
      for (int y = box.min().y(); y <= box.max().y(); ++y) {
        for (int x = box.min().x(); x <= box.max().x(); ++x, ++idx) {
          std::uint8_t& g = grid[idx];
          g &= static_cast<std::uint8_t>(~kFrontierBit);
          if (isFrontier(idx, Key(x, y, z))) {
            g |= kFrontierBit;
            ++num_frontiers;
          }
        }
      }
    }
  }

  // The grid indices of the frontier voxels, in grid order. Scans eight cells a word and
  // skips words without a frontier bit (most of the box): 16 M cells in a few ms.
  std::vector<std::size_t> frontierIndices() const {
    std::vector<std::size_t> out;
    out.reserve(num_frontiers);
    constexpr std::uint64_t kAnyFrontier = 0x0101010101010101ULL * kFrontierBit;
    const std::size_t n = grid.size(), words = n / 8;
    for (std::size_t w = 0; w < words; ++w) {
      std::uint64_t bits;
      std::memcpy(&bits, grid.data() + 8 * w, sizeof bits);
      if ((bits & kAnyFrontier) == 0) continue;
      for (std::size_t i = 8 * w; i < 8 * w + 8; ++i)
        if (grid[i] & kFrontierBit) out.push_back(i);
    }
    for (std::size_t i = 8 * words; i < n; ++i)
      if (grid[i] & kFrontierBit) out.push_back(i);
    return out;
  }

  class RayScan;  // integrateDepth's ray ends and free voxels, marked in ray_buf

  // integrateDepth's first stage: false and the reason for an input it cannot integrate.
  bool checkDepthInput(const cv::Mat& depth_m, const common::PinholeCamera& camera,
                       const common::Transform& T_W_C, std::string* why) const;

  // The free-fill depth of integrateDepth (empty when config.free_fill_radius_deg gives no
  // whole pixel, or free_no_depth_range_m is set): per pixel the nearest finite positive
  // depth within the (2 r + 1)^2 window (r: the angle in pixels), +inf where the window
  // holds none (a separable min filter).
  cv::Mat fillDepth(const cv::Mat& depth_m, const common::PinholeCamera& camera,
                    const Eigen::Matrix3d& R_W_C) const {
    // With free_no_depth_range_m every NaN pixel frees its ray that far already.
    if (config.free_no_depth_range_m > 0.0) return cv::Mat();
    const int r = static_cast<int>(std::lround(config.free_fill_radius_deg * M_PI / 180.0 *
                                               std::max(camera.fx(), camera.fy())));
    if (r <= 0) return cv::Mat();
    cv::Mat valid = depth_m.clone();
    const float inf = std::numeric_limits<float>::infinity();
    valid.forEach<float>([inf](float& d, const int*) {
      if (!(std::isfinite(d) && d > 0.f)) d = inf;
    });
    cv::Mat fill;
    cv::erode(valid, fill,
              cv::getStructuringElement(cv::MORPH_RECT, cv::Size(2 * r + 1, 2 * r + 1)),
              cv::Point(-1, -1), 1, cv::BORDER_CONSTANT, cv::Scalar::all(inf));
    if (!config.free_fill_below) return fill;
    // Where the window holds no depth and the ray rises (the sky is above the horizon; a ray
    // that goes down ends on the ground or a roof, whatever the image shows below it): the
    // least depth of the 2 r + 1 rows from the nearest pixel with depth below, in each column
    // (scanning up from the image's bottom row; a few wrong depths at the top of a wall are
    // outvoted by the right ones under them), then the least of those over the window's
    // 2 r + 1 columns.
    cv::Mat down;  // per pixel: the least depth of it and the 2 r rows under it
    cv::erode(valid, down, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(1, 2 * r + 1)),
              cv::Point(0, 0), 1, cv::BORDER_CONSTANT, cv::Scalar::all(inf));
    cv::Mat below(valid.size(), CV_32F);
    std::vector<float> last(static_cast<std::size_t>(valid.cols), inf);  // per column
    for (int y = valid.rows - 1; y >= 0; --y) {  // row by row, in memory order
      const float* v = valid.ptr<float>(y);
      const float* d = down.ptr<float>(y);
      float* b = below.ptr<float>(y);
      for (int x = 0; x < valid.cols; ++x) {
        b[x] = last[x];
        if (v[x] < inf) last[x] = d[x];
      }
    }
    cv::Mat below_strip;
    cv::erode(below, below_strip, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(2 * r + 1, 1)),
              cv::Point(-1, -1), 1, cv::BORDER_CONSTANT, cv::Scalar::all(inf));
    // The ray of pixel (x, y) rises when the world z of R_W_C (bx, by, 1) is positive: linear
    // in x and y.
    const double fx_inv = 1.0 / camera.fx(), fy_inv = 1.0 / camera.fy();
    const Eigen::Vector3d zr = R_W_C.row(2).transpose();
    for (int y = 0; y < fill.rows; ++y) {
      float* f = fill.ptr<float>(y);
      const float* b = below_strip.ptr<float>(y);
      const double by = (y - camera.cy()) * fy_inv;
      for (int x = 0; x < fill.cols; ++x) {
        if (f[x] < inf) continue;
        const double bx = (x - camera.cx()) * fx_inv;
        if (zr.x() * bx + zr.y() * by + zr.z() > 0.0) f[x] = b[x];
      }
    }
    return fill;
  }

  // Rebuilds the box grid from the octree's leaves.
  void rebuildGrid() {
    std::fill(grid.begin(), grid.end(), 0);
    counts = {grid.size(), 0, 0};
    if (tree->getRoot() == nullptr) {
      num_frontiers = 0;
      return;
    }
    for (auto it = tree->begin_leafs_bbx(octKey(box.min()), octKey(box.max())),
              end = tree->end_leafs_bbx();
         it != end; ++it) {
      const double half = 0.5 * it.getSize();
      const Eigen::Vector3d c(it.getX(), it.getY(), it.getZ());
      const Key lo = keyOf(c - Eigen::Vector3d::Constant(half - 0.5 * res), inv_res, kKeyBase)
                         .cwiseMax(box.min());
      const Key hi = keyOf(c + Eigen::Vector3d::Constant(half - 0.5 * res), inv_res, kKeyBase)
                         .cwiseMin(box.max());
      for (int z = lo.z(); z <= hi.z(); ++z) {
        for (int y = lo.y(); y <= hi.y(); ++y) {
          for (int x = lo.x(); x <= hi.x(); ++x) mirrorNode(box.index(Key(x, y, z)), &*it, nullptr);
        }
      }
    }
    recomputeFrontiers();
  }
};

VolumetricMap::VolumetricMap(const Config& config) : impl_(std::make_unique<Impl>(config)) {}
VolumetricMap::~VolumetricMap() = default;
VolumetricMap::VolumetricMap(VolumetricMap&&) noexcept = default;
VolumetricMap& VolumetricMap::operator=(VolumetricMap&&) noexcept = default;

const VolumetricMap::Config& VolumetricMap::config() const { return impl_->config; }

// The rays of one depth map (PAPER.md IV.D: occupied at the measured depth, free along
// the ray): their end voxels, one ray per distinct end, and the free voxels the rays cross.
// Each voxel is taken once per map through flags in the map's ray buffer, a cube of
// 2 ray_half + 1 voxels a side centred on the camera's voxel, whose marked cells are cleared again
// by clear() (and at the latest when the scan ends, so that no exit leaves marks behind).
class VolumetricMap::Impl::RayScan {
 public:
  RayScan(Impl* m, const Eigen::Vector3d& o_W)
      : m_(*m),
        o_W_(o_W),
        cube_(keyOf(o_W, m->inv_res, kKeyBase) - Key::Constant(m->ray_half),
              keyOf(o_W, m->inv_res, kKeyBase) + Key::Constant(m->ray_half)) {
    if (m_.ray_buf.empty()) m_.ray_buf.assign(cube_.size(), 0);
  }
  ~RayScan() { clear(); }
  RayScan(const RayScan&) = delete;
  RayScan& operator=(const RayScan&) = delete;

  // Stage 2: the ray end of every pixel_stride-th pixel: a hit voxel at a valid depth
  // within max_range_m, a free end at max_range_m beyond it, and (free_no_depth_range_m
  // > 0) a free end at that range for a pixel without depth. Counts pixels in *stats.
  // fill_m (Impl::fillDepth, empty when off): per pixel the nearest depth within the
  // fill window, +inf where there is none; a NaN pixel frees its ray up to that depth less
  // free_fill_margin_m.
  void unproject(const cv::Mat& depth_m, const cv::Mat& fill_m, const common::PinholeCamera& camera,
                 const common::Transform& T_W_C, IntegrationStats* stats) {
    const Eigen::Matrix3f R = T_W_C.rotation().cast<float>();
    const Eigen::Vector3f t = o_W_.cast<float>();
    const float fx_inv = static_cast<float>(1.0 / camera.fx());
    const float fy_inv = static_cast<float>(1.0 / camera.fy());
    const float cx = static_cast<float>(camera.cx()), cy = static_cast<float>(camera.cy());
    const double max_range = m_.config.max_range_m;
    const double no_depth_range = m_.config.free_no_depth_range_m;
    const int stride = m_.config.pixel_stride;
    const float fill_margin = static_cast<float>(m_.config.free_fill_margin_m);
    const float min_fill = static_cast<float>(m_.res);
    for (int y = 0; y < depth_m.rows; y += stride) {
      const float* row = depth_m.ptr<float>(y);
      const float* fill_row = fill_m.empty() ? nullptr : fill_m.ptr<float>(y);
      const float by = (static_cast<float>(y) - cy) * fy_inv;
      for (int x = 0; x < depth_m.cols; x += stride) {
        const float d = row[x];
        const float bx = (static_cast<float>(x) - cx) * fx_inv;
        if (std::isnan(d)) {
          ++stats->pixels_nan;
          const float z_fill = fill_row ? fill_row[x] - fill_margin : 0.f;
          if (std::isfinite(z_fill) && z_fill > min_fill) {
            ++stats->pixels_filled;
            const Eigen::Vector3d ray =
                (R * Eigen::Vector3f(bx, by, 1.f)).cast<double>() * static_cast<double>(z_fill);
            const double r = ray.norm();
            addFreeEnd(o_W_ + (r > max_range ? ray * (max_range / r) : ray));
          } else if (no_depth_range > 0.0) {
            const Eigen::Vector3d dir =
                (R * Eigen::Vector3f(bx, by, 1.f)).cast<double>().normalized();
            addFreeEnd(o_W_ + dir * no_depth_range);
          }
          continue;
        }
        if (!std::isfinite(d) || d <= 0.f) {
          ++stats->pixels_invalid;
          continue;
        }
        ++stats->pixels_used;
        const Eigen::Vector3d p_W = (R * Eigen::Vector3f(bx * d, by * d, d) + t).cast<double>();
        const double r = (p_W - o_W_).norm();
        if (r > max_range) {
          ++stats->pixels_far;
          addFreeEnd(o_W_ + (p_W - o_W_) * (max_range / r));
          continue;
        }
        addHit(keyOf(p_W, m_.inv_res, kKeyBase));
      }
    }
  }

  // True when unproject found no ray at all.
  bool empty() const { return hits_.empty() && free_end_points_.empty(); }
  std::size_t rays() const { return hits_.size() + free_end_points_.size(); }

  // Stage 3: the free voxels of every ray, to the centre of a hit voxel (excluded) or to a
  // free end (included).
  // A ray stops at a confirmed surface well before its end (ray_block_probability): the
  // surface voxel and what lies behind it stay as they are, and the hit there is dropped
  // (a miss on the blocking voxel would let a wall decay under its own outliers: replayed on
  // the church, 10.7 k free voxels inside it instead of 2.3 k). Returns the blocked rays.
  std::size_t castRays() {
    std::size_t blocked = 0;
    hit_blocked_.assign(hits_.size(), 0);
    for (std::size_t i = 0; i < hits_.size(); ++i) {
      if (!castTo(m_.centre(hits_[i]))) {
        hit_blocked_[i] = 1;
        ++blocked;
      }
    }
    for (const Eigen::Vector3d& p : free_end_points_) {
      if (castTo(p)) {
        markFree(keyOf(p, m_.inv_res, kKeyBase));
      } else {
        ++blocked;
      }
    }
    return blocked;
  }

  // Stage 4: the occupancy update, hits first, then the free voxels that are no hit of this
  // map (occupied wins within one scan); clears the ray buffer. Returns the box voxels whose
  // state changed.
  std::vector<std::size_t> updateVoxels(IntegrationStats* stats) {
    std::vector<std::size_t> changed;
    for (std::size_t i = 0; i < hits_.size(); ++i) {
      if (!hit_blocked_[i]) m_.updateVoxel(hits_[i], true, &changed);
    }
    for (const Key& k : free_cells_) {
      if (m_.ray_buf[local(k)] & kRayHit) continue;
      m_.updateVoxel(k, false, &changed);
      ++stats->free_updates;
    }
    stats->occupied_updates =
        hits_.size() - static_cast<std::size_t>(
                           std::count(hit_blocked_.begin(), hit_blocked_.end(), std::uint8_t{1}));
    clear();
    return changed;
  }

  // Unmarks every ray buffer cell this scan marked.
  void clear() {
    for (std::size_t li : touched_) m_.ray_buf[li] = 0;
    touched_.clear();
  }

 private:
  // Index of key k in the ray buffer (k within ray_half voxels of the camera's voxel).
  std::size_t local(const Key& k) const { return cube_.index(k); }
  // Sets flag in the buffer cell of k; false if it was set already.
  bool mark(const Key& k, std::uint8_t flag) {
    const std::size_t li = local(k);
    std::uint8_t& b = m_.ray_buf[li];
    if (b & flag) return false;
    if (b == 0) touched_.push_back(li);
    b |= flag;
    return true;
  }
  void addHit(const Key& k) {
    if (mark(k, kRayHit)) hits_.push_back(k);
  }
  void addFreeEnd(const Eigen::Vector3d& p_W) {
    if (mark(keyOf(p_W, m_.inv_res, kKeyBase), kRayEnd)) free_end_points_.push_back(p_W);
  }
  // Marks the voxels from the camera to end_W (end's excluded) free; false if a confirmed
  // surface stopped the ray first (castRays).
  bool castTo(const Eigen::Vector3d& end_W) {
    const bool blocking = m_.block_logodds > 0.f;
    return traverse(o_W_, end_W, m_.res, kKeyBase, [&](const Key& k) {
      return !(blocking && m_.blocksRay(k, end_W)) && markFree(k);
    });
  }
  bool markFree(const Key& k) {
    if (mark(k, kRayFree)) free_cells_.push_back(k);
    return true;  // the traversal goes on
  }

  Impl& m_;
  const Eigen::Vector3d o_W_;
  const BoxGrid cube_;                // the ray buffer's keys
  std::vector<std::size_t> touched_;  // ray buffer cells to clear
  std::vector<Key> hits_, free_cells_;
  std::vector<std::uint8_t> hit_blocked_;  // per hit: its ray stopped at a confirmed surface
  std::vector<Eigen::Vector3d> free_end_points_;
};

bool VolumetricMap::Impl::checkDepthInput(const cv::Mat& depth_m,
                                          const common::PinholeCamera& camera,
                                          const common::Transform& T_W_C, std::string* why) const {
  std::string reason;
  if (depth_m.empty()) return common::invalid(why, "empty depth map");
  if (depth_m.type() != CV_32FC1) return common::invalid(why, "depth map is not 32FC1");
  if (!camera.isValid(&reason)) return common::invalid(why, "invalid camera: " + reason);
  if (depth_m.cols != camera.width() || depth_m.rows != camera.height()) {
    std::ostringstream s;
    s << "depth map is " << depth_m.cols << "x" << depth_m.rows << " px, camera is "
      << camera.width() << "x" << camera.height();
    return common::invalid(why, s.str());
  }
  if (!common::isValidTransform(T_W_C, 1e-4))
    return common::invalid(why, "pose is not a finite rigid transform");
  const Eigen::Vector3d o_W = T_W_C.translation();
  // The ray buffer around the camera must lie in the octree's key range.
  const Key ok = keyOf(o_W, inv_res, kKeyBase);
  if (!inExtent(o_W) || !keyInTree((ok.array() - ray_half).matrix()) ||
      !keyInTree((ok.array() + ray_half).matrix())) {
    return common::invalid(why, "camera too far from the origin for the octree");
  }
  return true;
}

bool VolumetricMap::integrateDepth(const cv::Mat& depth_m, const common::PinholeCamera& camera,
                                   const common::Transform& T_W_C, IntegrationStats* stats_out,
                                   std::string* why) {
  Impl& m = *impl_;
  if (!m.checkDepthInput(depth_m, camera, T_W_C, why)) return false;
  IntegrationStats stats;
  const auto t0 = std::chrono::steady_clock::now();
  Impl::RayScan scan(&m, T_W_C.translation());
  scan.unproject(depth_m, m.fillDepth(depth_m, camera, T_W_C.rotation()), camera, T_W_C, &stats);
  if (scan.empty()) {
    std::ostringstream s;
    s << "no valid depth pixel (" << stats.pixels_nan << " NaN, " << stats.pixels_invalid
      << " infinite or <= 0)";
    return common::invalid(why, s.str());
  }
  stats.rays_blocked = scan.castRays();
  stats.rays = scan.rays();
  stats.raycast_ms = msSince(t0);

  const auto t1 = std::chrono::steady_clock::now();
  std::vector<std::size_t> changed = scan.updateVoxels(&stats);
  m.freeBody(T_W_C.translation(), &changed);
  stats.changed_in_box = changed.size();
  stats.update_ms = msSince(t1);

  const auto t2 = std::chrono::steady_clock::now();
  m.updateFrontiers(changed);
  stats.frontier_ms = msSince(t2);
  if (stats_out) *stats_out = stats;
  return true;
}

VoxelState VolumetricMap::state(const Eigen::Vector3d& p_W) const {
  if (!impl_->inExtent(p_W)) return VoxelState::kUnknown;
  return impl_->stateOf(keyOf(p_W, impl_->inv_res, kKeyBase));
}

bool VolumetricMap::isFrontier(const Eigen::Vector3d& p_W) const {
  const Impl& m = *impl_;
  if (!m.inExtent(p_W)) return false;
  const Key k = keyOf(p_W, m.inv_res, kKeyBase);
  return m.box.contains(k) && (m.grid[m.box.index(k)] & kFrontierBit) != 0;
}

StateCounts VolumetricMap::countInBox(const BoundingBox& box) const {
  const Impl& m = *impl_;
  StateCounts c;
  if (!box.isValid()) return c;  // (cost: one lookup per voxel of the box)
  // Voxels whose centres (k - base + 0.5) res lie in [min, max].
  const Eigen::Vector3d lo_f = box.min_W * m.inv_res - Eigen::Vector3d::Constant(0.5);
  const Eigen::Vector3d hi_f = box.max_W * m.inv_res - Eigen::Vector3d::Constant(0.5);
  Key lo, hi;
  for (int i = 0; i < 3; ++i) {
    lo[i] = std::max(0, static_cast<int>(std::ceil(lo_f[i])) + kKeyBase);
    hi[i] = std::min(kMaxKey, static_cast<int>(std::floor(hi_f[i])) + kKeyBase);
  }
  for (int z = lo.z(); z <= hi.z(); ++z) {
    for (int y = lo.y(); y <= hi.y(); ++y) {
      for (int x = lo.x(); x <= hi.x(); ++x) {
        switch (m.stateOf(Key(x, y, z))) {
          case VoxelState::kUnknown:
            ++c.unknown;
            break;
          case VoxelState::kFree:
            ++c.free;
            break;
          case VoxelState::kOccupied:
            ++c.occupied;
            break;
        }
      }
    }
  }
  return c;
}

StateCounts VolumetricMap::boxCounts() const {
  StateCounts c;
  c.unknown = impl_->counts[0];
  c.free = impl_->counts[1];
  c.occupied = impl_->counts[2];
  return c;
}

double VolumetricMap::exploredFraction() const {
  const auto& c = impl_->counts;
  return static_cast<double>(c[1] + c[2]) / static_cast<double>(impl_->grid.size());
}

bool VolumetricMap::isSegmentFree(const Eigen::Vector3d& a_W, const Eigen::Vector3d& b_W,
                                  bool unknown_blocks) const {
  const Impl& m = *impl_;
  if (!m.inExtent(a_W) || !m.inExtent(b_W)) return false;
  return traverse(a_W, b_W, m.res, kKeyBase, [&](const Key& k) {
    const VoxelState s = m.stateOf(k);
    return !(s == VoxelState::kOccupied || (unknown_blocks && s == VoxelState::kUnknown));
  });
}

std::size_t VolumetricMap::countVisible(const Eigen::Vector3d& from_W,
                                        const std::vector<Eigen::Vector3d>& targets_W,
                                        bool unknown_blocks) const {
  std::size_t n = 0;
  for (const Eigen::Vector3d& t : targets_W) n += isSegmentFree(from_W, t, unknown_blocks) ? 1 : 0;
  return n;
}

bool VolumetricMap::isOccupiedNear(const Eigen::Vector3d& p_W, double radius_m,
                                   double min_z_W) const {
  const Impl& m = *impl_;
  if (!(radius_m >= 0.0 && radius_m <= 50.0 * m.res)) return false;
  if (!m.inExtent(p_W + Eigen::Vector3d::Constant(radius_m)) ||
      !m.inExtent(p_W - Eigen::Vector3d::Constant(radius_m)))
    return false;
  const Key k = keyOf(p_W, m.inv_res, kKeyBase);
  const int r = static_cast<int>(std::floor(radius_m * m.inv_res + 1e-9));
  const int r2 = static_cast<int>(std::floor(radius_m * m.inv_res * radius_m * m.inv_res + 1e-9));
  for (int dz = -r; dz <= r; ++dz) {
    if (m.centre(k + Key(0, 0, dz)).z() < min_z_W) continue;
    for (int dy = -r; dy <= r; ++dy) {
      const int rem = r2 - dz * dz - dy * dy;
      if (rem < 0) continue;
      const int rx = static_cast<int>(std::floor(std::sqrt(static_cast<double>(rem)) + 1e-9));
      for (int dx = -rx; dx <= rx; ++dx) {
        const Key n = k + Key(dx, dy, dz);
        const VoxelState s = m.box.contains(n)
                                 ? static_cast<VoxelState>(m.grid[m.box.index(n)] & kStateMask)
                                 : m.treeState(n);
        if (s == VoxelState::kOccupied) return true;
      }
    }
  }
  return false;
}

bool VolumetricMap::isSphereInCollision(const Eigen::Vector3d& centre_W, double radius_m,
                                        bool unknown_is_occupied) const {
  const Impl& m = *impl_;
  // Outside the octree, a non-finite centre or a radius over 1000 voxels: in collision.
  if (!(radius_m >= 0.0 && radius_m <= 1000.0 * m.res) ||
      !m.inExtent(centre_W + Eigen::Vector3d::Constant(radius_m)) ||
      !m.inExtent(centre_W - Eigen::Vector3d::Constant(radius_m))) {
    return true;
  }
  const Key lo = keyOf(centre_W - Eigen::Vector3d::Constant(radius_m), m.inv_res, kKeyBase);
  const Key hi = keyOf(centre_W + Eigen::Vector3d::Constant(radius_m), m.inv_res, kKeyBase);
  const double r2 = radius_m * radius_m;
  for (int z = lo.z(); z <= hi.z(); ++z) {
    for (int y = lo.y(); y <= hi.y(); ++y) {
      for (int x = lo.x(); x <= hi.x(); ++x) {
        const Key k(x, y, z);
        // Squared distance from the centre to the voxel's cube.
        const Eigen::Vector3d vmin =
            (k.cast<double>() - Eigen::Vector3d::Constant(kKeyBase)) * m.res;
        const Eigen::Vector3d vmax = vmin + Eigen::Vector3d::Constant(m.res);
        const Eigen::Vector3d closest = centre_W.cwiseMax(vmin).cwiseMin(vmax);
        if ((closest - centre_W).squaredNorm() > r2) continue;
        const VoxelState s = m.stateOf(k);
        if (s == VoxelState::kOccupied || (unknown_is_occupied && s == VoxelState::kUnknown)) {
          return true;
        }
      }
    }
  }
  return false;
}

std::size_t VolumetricMap::numFrontiers() const { return impl_->num_frontiers; }

std::vector<Eigen::Vector3d> VolumetricMap::frontierVoxels() const {
  const Impl& m = *impl_;
  std::vector<Eigen::Vector3d> out;
  out.reserve(m.num_frontiers);
  for (std::size_t i : m.frontierIndices()) out.push_back(m.centre(m.box.key(i)));
  return out;
}

std::vector<FrontierCluster> VolumetricMap::frontierClusters() const {
  const Impl& m = *impl_;
  const std::vector<std::size_t> fr = m.frontierIndices();
  // Assigned frontier voxels, by grid index (a bit per box voxel: 2 MB for the church box,
  // cheaper than hashing every neighbour lookup).
  std::vector<bool> assigned(m.grid.size(), false);
  const double radius = 0.5 * m.config.max_cluster_extent_m;
  const double r2 = radius * radius;
  std::vector<FrontierCluster> clusters;
  std::vector<std::size_t> queue;
  for (std::size_t s = 0; s < fr.size(); ++s) {
    if (assigned[fr[s]]) continue;
    const Key seed_k = m.box.key(fr[s]);
    const Eigen::Vector3d seed = m.centre(seed_k);
    queue.assign(1, fr[s]);
    assigned[fr[s]] = true;
    FrontierCluster c;
    Eigen::Vector3d normal_sum = Eigen::Vector3d::Zero();
    for (std::size_t q = 0; q < queue.size(); ++q) {
      const Key k = m.box.key(queue[q]);
      const Eigen::Vector3d p = m.centre(k);
      c.voxels_W.push_back(p);
      c.extent_m = std::max(c.extent_m, (p - seed).norm());
      // Direction toward the unknown 6-neighbours.
      Eigen::Vector3d n = Eigen::Vector3d::Zero();
      m.box.forEachFaceNeighbourStep(queue[q], k, [&](std::size_t j, int axis, int sign) {
        if ((m.grid[j] & kStateMask) == 0) n[axis] += sign;
      });
      if (n.squaredNorm() > 0.0) normal_sum += n.normalized();
      for (int dz = -1; dz <= 1; ++dz) {
        for (int dy = -1; dy <= 1; ++dy) {
          for (int dx = -1; dx <= 1; ++dx) {
            const Key nk = k + Key(dx, dy, dz);
            if ((dx == 0 && dy == 0 && dz == 0) || !m.box.contains(nk)) continue;
            const std::size_t gi = m.box.index(nk);
            if (!(m.grid[gi] & kFrontierBit) || assigned[gi]) continue;
            if ((m.centre(nk) - seed).squaredNorm() > r2) continue;
            assigned[gi] = true;
            queue.push_back(gi);
          }
        }
      }
    }
    if (c.voxels_W.size() < m.config.min_cluster_voxels) continue;
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    for (const auto& p : c.voxels_W) sum += p;
    c.centroid_W = sum / static_cast<double>(c.voxels_W.size());
    if (normal_sum.norm() > 1e-9) c.normal_W = normal_sum.normalized();
    clusters.push_back(std::move(c));
  }
  return clusters;
}

ReinitStats VolumetricMap::reinitialize(const std::vector<Eigen::Vector3d>& points_W,
                                        const std::vector<common::Transform>& keyframe_T_W_C,
                                        const common::PinholeCamera& camera) {
  Impl& m = *impl_;
  ReinitStats st;
  const auto t0 = std::chrono::steady_clock::now();
  clear();
  // Occupied voxels from the surfel positions.
  std::unordered_set<std::uint64_t> seen;
  seen.reserve(points_W.size());
  for (const Eigen::Vector3d& p : points_W) {
    if (!m.inExtent(p)) continue;
    const Key k = keyOf(p, m.inv_res, kKeyBase);
    ++st.points_used;
    const std::uint64_t h = (static_cast<std::uint64_t>(k.x()) << 32) |
                            (static_cast<std::uint64_t>(k.y()) << 16) |
                            static_cast<std::uint64_t>(k.z());
    if (!seen.insert(h).second) continue;
    m.updateVoxel(k, true, nullptr);
  }
  st.occupied_voxels = seen.size();

  // Coarse grid (cells of 2 x 2 x 2 voxels: coarse key = key / 2) over the box.
  const double cres = 2.0 * m.res;
  const int cbase = kKeyBase / 2;
  const auto coarseKey = [](const Key& k) { return Key(k.x() >> 1, k.y() >> 1, k.z() >> 1); };
  const BoxGrid coarse_box(coarseKey(m.box.min()), coarseKey(m.box.max()));
  std::vector<std::uint8_t> coarse(coarse_box.size(), 0);
  std::vector<Key> targets;
  for (std::size_t i = 0; i < m.grid.size(); ++i) {
    if ((m.grid[i] & kStateMask) != static_cast<std::uint8_t>(VoxelState::kOccupied)) continue;
    const Key c = coarseKey(m.box.key(i));
    std::uint8_t& b = coarse[coarse_box.index(c)];
    if (b & kCoarseOccupied) continue;
    b |= kCoarseOccupied;
    targets.push_back(c);
  }
  const double max_range2 = m.config.max_range_m * m.config.max_range_m;
  const bool use_camera = camera.isValid(nullptr);
  for (const common::Transform& T_W_C : keyframe_T_W_C) {
    if (!common::isValidTransform(T_W_C, 1e-4)) continue;
    const Eigen::Vector3d o = T_W_C.translation();
    if (!m.config.bbox.contains(o)) continue;
    ++st.poses_used;
    const common::Transform T_C_W = T_W_C.inverse(Eigen::Isometry);
    for (const Key& c : targets) {
      const Eigen::Vector3d cc = (c.cast<double>() - Eigen::Vector3d::Constant(cbase - 0.5)) * cres;
      if ((cc - o).squaredNorm() > max_range2) continue;
      if (use_camera) {
        const Eigen::Vector3d p_C = T_C_W * cc;
        Eigen::Vector2d uv;
        if (!camera.projectToImage(p_C, &uv)) continue;
      }
      ++st.rays;
      const bool reached = traverse(o, cc, cres, cbase, [&](const Key& ck) {
        if (!coarse_box.contains(ck)) return false;
        std::uint8_t& b = coarse[coarse_box.index(ck)];
        if (b & kCoarseOccupied) return false;
        b |= kCoarseFree;
        return true;
      });
      if (!reached) ++st.rays_blocked;
    }
  }
  // Free the voxels of the free coarse cells (never an occupied one).
  for (std::size_t i = 0; i < coarse.size(); ++i) {
    if (coarse[i] != kCoarseFree) continue;
    const Key c = coarse_box.key(i);
    for (int dz = 0; dz < 2; ++dz) {
      for (int dy = 0; dy < 2; ++dy) {
        for (int dx = 0; dx < 2; ++dx) {
          const Key k(2 * c.x() + dx, 2 * c.y() + dy, 2 * c.z() + dz);
          if (!m.box.contains(k)) continue;
          if ((m.grid[m.box.index(k)] & kStateMask) != 0) continue;
          m.updateVoxel(k, false, nullptr);
          ++st.free_voxels;
        }
      }
    }
  }
  m.recomputeFrontiers();
  st.ms = msSince(t0);
  return st;
}

std::vector<Eigen::Vector3d> VolumetricMap::occupiedVoxels(bool box_only) const {
  const Impl& m = *impl_;
  std::vector<Eigen::Vector3d> out;
  if (m.tree->getRoot() == nullptr) return out;
  for (auto it = m.tree->begin_leafs(), end = m.tree->end_leafs(); it != end; ++it) {
    if (!m.tree->isNodeOccupied(*it)) continue;
    const double half = 0.5 * it.getSize();
    const Eigen::Vector3d c(it.getX(), it.getY(), it.getZ());
    const Key lo = keyOf(c - Eigen::Vector3d::Constant(half - 0.5 * m.res), m.inv_res, kKeyBase);
    const Key hi = keyOf(c + Eigen::Vector3d::Constant(half - 0.5 * m.res), m.inv_res, kKeyBase);
    for (int z = lo.z(); z <= hi.z(); ++z) {
      for (int y = lo.y(); y <= hi.y(); ++y) {
        for (int x = lo.x(); x <= hi.x(); ++x) {
          const Key k(x, y, z);
          if (box_only && !m.box.contains(k)) continue;
          out.push_back(m.centre(k));
        }
      }
    }
  }
  return out;
}

std::string VolumetricMap::toBinary() const {
  std::ostringstream s(std::ios::out | std::ios::binary);
  impl_->tree->writeBinaryData(s);
  return s.str();
}

bool VolumetricMap::fromBinary(const std::string& data, double resolution_m, std::string* why) {
  Impl& m = *impl_;
  if (!(std::abs(resolution_m - m.res) <= 1e-9 * m.res)) {
    if (why) {
      std::ostringstream s;
      s << "resolution " << resolution_m << " m differs from the map's " << m.res << " m";
      *why = s.str();
    }
    return false;
  }
  std::unique_ptr<octomap::OcTree> tree = m.newTree();
  if (!data.empty()) {
    std::string reason;
    if (!validOctreeData(data, &reason)) {
      if (why) *why = reason;
      return false;
    }
    std::istringstream s(data, std::ios::in | std::ios::binary);
    tree->readBinaryData(s);
    if (s.fail()) {
      if (why) *why = "octree data could not be read";
      return false;
    }
  }
  m.tree = std::move(tree);
  m.rebuildGrid();
  return true;
}

bool VolumetricMap::writeFile(const std::string& path, std::string* why) const {
  const octomap::OcTree& tree = *impl_->tree;
  return common::writeFileAtomically(
      path,
      [&tree](std::ostream& out, std::string* write_why) {
        return tree.writeBinaryConst(out) || common::invalid(write_why, "OctoMap refused to write");
      },
      why);
}

bool VolumetricMap::writeCheckpoint(const std::string& path, std::string* why) const {
  const octomap::OcTree& tree = *impl_->tree;
  return common::writeFileAtomically(
      path,
      [&tree](std::ostream& out, std::string* write_why) {
        return tree.write(out) || common::invalid(write_why, "OctoMap refused to write");
      },
      why);
}

bool VolumetricMap::readCheckpoint(const std::string& path, std::string* why) {
  Impl& m = *impl_;
  std::ifstream in(path, std::ios::binary);
  if (!in) return common::invalid(why, "cannot open the checkpoint " + path);
  std::unique_ptr<octomap::AbstractOcTree> read(octomap::AbstractOcTree::read(in));
  auto* tree = dynamic_cast<octomap::OcTree*>(read.get());
  if (tree == nullptr)
    return common::invalid(why, path + " is not an OctoMap OcTree file (.ot) with probabilities");
  if (!(std::abs(tree->getResolution() - m.res) <= 1e-9 * m.res)) {
    std::ostringstream s;
    s << path << ": resolution " << tree->getResolution() << " m differs from the map's " << m.res
      << " m";
    return common::invalid(why, s.str());
  }
  std::unique_ptr<octomap::OcTree> fresh = m.newTree();
  fresh->swapContent(*tree);
  m.tree = std::move(fresh);
  m.rebuildGrid();
  return true;
}

void VolumetricMap::clear() {
  Impl& m = *impl_;
  m.tree->clear();
  std::fill(m.grid.begin(), m.grid.end(), 0);
  m.counts = {m.grid.size(), 0, 0};
  m.num_frontiers = 0;
}

std::size_t VolumetricMap::numLeafNodes() const {
  return impl_->tree->getRoot() == nullptr ? 0 : impl_->tree->getNumLeafNodes();
}

std::size_t VolumetricMap::memoryBytes() const {
  return impl_->tree->memoryUsage() + impl_->grid.size() + impl_->ray_buf.size();
}

Eigen::Vector3d VolumetricMap::voxelCentre(const Eigen::Vector3d& p_W) const {
  if (!impl_->inExtent(p_W)) return p_W;
  return impl_->centre(keyOf(p_W, impl_->inv_res, kKeyBase));
}

}  // namespace volumetric
}  // namespace active_mvs
