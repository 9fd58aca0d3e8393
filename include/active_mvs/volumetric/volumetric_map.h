/// \file
/// The volumetric map M of PAPER.md (sections III, IV.D, V.A): an OctoMap occupancy octree
/// [Hornung et al. 2013] built online from depth maps, with a dense state mirror over the
/// exploration bounding box for constant-time queries, incrementally maintained frontiers,
/// frontier clustering for the global planner, re-initialisation from surfels after a loop
/// closure, and octomap's binary serialisation. OctoMap headers stay in the source file.
#pragma once

#include <cstddef>
#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "active_mvs/common/pinhole_camera.h"
#include "active_mvs/common/se3.h"

namespace active_mvs {
namespace volumetric {

/// Occupancy state of a voxel (OctoMap's three states: no node, below / above threshold).
enum class VoxelState : std::uint8_t { kUnknown = 0, kFree = 1, kOccupied = 2 };

/// "unknown", "free" or "occupied".
const char* toString(VoxelState state);

/// An axis-aligned box in world, metres. There is no default box: the space to explore is
/// the scene's (its `bounding_box`), so a default-constructed box is unset (NaN corners)
/// and invalid until both corners are given.
struct BoundingBox {
  Eigen::Vector3d min_W = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  Eigen::Vector3d max_W = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  /// True if min < max on every axis and all values are finite; why says "bbox is not set"
  /// for a default-constructed box.
  bool isValid(std::string* why = nullptr) const;
  bool contains(const Eigen::Vector3d& p_W) const {
    return (p_W.array() >= min_W.array()).all() && (p_W.array() <= max_W.array()).all();
  }
};

/// Counts of voxels by state.
struct StateCounts {
  std::size_t unknown = 0;
  std::size_t free = 0;
  std::size_t occupied = 0;
  std::size_t total() const { return unknown + free + occupied; }
};

/// A cluster of frontier voxels (PAPER.md V.A, V_i of V_front).
struct FrontierCluster {
  Eigen::Vector3d centroid_W = Eigen::Vector3d::Zero();  ///< mean of the voxel centres
  /// Unit mean direction from the frontier voxels toward their unknown 6-neighbours (the
  /// direction a view should look along to see into the unknown); zero if they cancel.
  Eigen::Vector3d normal_W = Eigen::Vector3d::Zero();
  std::vector<Eigen::Vector3d> voxels_W;  ///< centres of the frontier voxels, metres
  double extent_m = 0.0;                  ///< largest distance of a voxel centre to the seed
};

/// What one integration did (counts and timings).
struct IntegrationStats {
  std::size_t pixels_used = 0;       ///< pixels visited with a finite positive depth
  std::size_t pixels_nan = 0;        ///< pixels without depth (NaN)
  std::size_t pixels_invalid = 0;    ///< pixels with +-inf or a depth <= 0 (skipped)
  std::size_t pixels_far = 0;        ///< farther than max_range_m (free ray only, no hit)
  std::size_t rays_blocked = 0;      ///< stopped at a confirmed surface (hit dropped)
  std::size_t pixels_filled = 0;     ///< without depth, ray freed to a neighbour's depth (fill)
  std::size_t rays = 0;              ///< rays cast after discretising the end points
  std::size_t occupied_updates = 0;  ///< voxels updated as hit
  std::size_t free_updates = 0;      ///< voxels updated as miss
  std::size_t changed_in_box = 0;    ///< box voxels whose state changed
  double raycast_ms = 0.0;           ///< unprojection, discretisation, ray casting
  double update_ms = 0.0;            ///< octree and box-grid updates
  double frontier_ms = 0.0;          ///< incremental frontier update
};

/// What a re-initialisation did.
struct ReinitStats {
  std::size_t points_used = 0;      ///< finite surfel positions
  std::size_t occupied_voxels = 0;  ///< distinct occupied voxels
  std::size_t poses_used = 0;       ///< keyframe poses inside the box
  std::size_t rays = 0;             ///< coarse rays cast
  std::size_t rays_blocked = 0;     ///< stopped at an occupied coarse cell before the target
  std::size_t free_voxels = 0;      ///< voxels set free
  double ms = 0.0;
};

/// The OctoMap volumetric map with frontiers. Not thread safe (one writer, no concurrent
/// readers while it writes); all queries are const and may run concurrently with each other.
class VolumetricMap {
 public:
  struct Config {
    double resolution_m = 0.2;  ///< leaf size (0.2 m: 16 M voxels in a 64 x 56 x 36 m box)
    double prob_hit = 0.7;      ///< sensor model, OctoMap defaults
    double prob_miss = 0.4;
    double clamping_min = 0.1192;  ///< occupancy clamping (OctoMap defaults)
    double clamping_max = 0.971;
    double occupancy_threshold = 0.5;  ///< occupied above, free below
    /// Rays are cut here: points farther away free the cells up to this range, no hit.
    double max_range_m = 20.0;
    BoundingBox bbox;      ///< space to explore: frontiers, explored fraction, dense grid
    int pixel_stride = 1;  ///< integrate every n-th pixel in x and y (1: 34 ms per 752x480 map)
    /// > 0: pixels without depth free their ray up to this range (no hit). Off (0) by
    /// default: REMODE leaves a pixel NaN when it did not converge, not when it saw nothing.
    double free_no_depth_range_m = 0.0;
    /// > 0: a pixel without depth frees its ray up to the nearest depth found within this
    /// angle of it (a square window of that half-width in pixels: the angle times the focal
    /// length), less free_fill_margin_m (no hit). MVS leaves the inside of weakly textured
    /// patches and most of the far, oblique ground without depth while the texture around
    /// them converges; whatever lies in front of such a patch shows its own converged
    /// outline, which then bounds the freed rays around it, and the inside of a textureless
    /// patch wider than twice the window stays unknown. 0: off (only pixels with depth free
    /// their rays). Unused when free_no_depth_range_m > 0 (which frees every NaN ray).
    double free_fill_radius_deg = 2.0;
    /// With the fill on: a pixel without depth whose window holds none either and whose ray
    /// rises (the sky above a structure) frees its ray up to the least depth of the 2 r + 1
    /// rows from the nearest pixel with depth below it, over the window's columns (the
    /// image's next depths downwards), less free_fill_margin_m. Falling rays are left alone:
    /// they end on the ground or a roof whatever lies below them in the image (a roof's
    /// wrong depths freed the nave of the church from above: a collision at 22.7 min). What stands
    /// in front of that depth and covers the pixel stands on something: its lower outline lies
    /// between the two pixels and, having contrast against what is behind it, has depth of its own,
    /// which then bounds the fill instead. The camera has no roll (a multirotor's camera rolls only
    /// a few degrees), so "below" in the image is down in the world. Without it the sky is never
    /// freed and the space above the camera stays unknown: the vehicle cannot climb to the views of
    /// a structure's upper parts. false: the window only.
    bool free_fill_below = true;
    /// The freed ray stops this far short of the nearest depth (the depth filter's
    /// convergence sigma is 0.2 m: 2.5 sigma).
    double free_fill_margin_m = 0.5;
    /// > 0: a ray stops at a box voxel whose occupancy is at least this probability (a
    /// surface that several depth maps confirmed) if the voxel lies more than
    /// ray_block_margin_m before the ray's end; a hit behind it is dropped. Monocular MVS
    /// converges wrongly on repeated texture (brick courses, tiles) to depths metres behind
    /// the wall, and each such ray would otherwise free the wall and the inside of the
    /// building. 0: off (OctoMap's rule: every ray frees every voxel before its end).
    double ray_block_probability = 0.8;
    /// Rays pass confirmed voxels this close to their end: a surface seen at a grazing angle
    /// is crossed by the rays to its own farther points (a 0.2 m voxel layer over 1 m of ray
    /// below 11 degrees of incidence), and a depth a little behind a surface is noise.
    double ray_block_margin_m = 1.0;
    /// > 0: after each depth map, the voxels whose centres lie within this distance of the
    /// camera are set free with the clamping minimum's certainty: the vehicle is there, so
    /// nothing else is (rotor tips 0.32 m from the centre, the camera near it). A wrong MVS
    /// depth next to the camera would otherwise sit inside the vehicle ("in collision with
    /// occupied space") and, confirmed, stop every ray through it. 0: off.
    double body_radius_m = 0.3;
    /// Frontier clusters: region growing over 26-connected frontier voxels within
    /// max_cluster_extent_m / 2 of the cluster's seed, so no cluster is wider than this.
    double max_cluster_extent_m = 4.0;
    std::size_t min_cluster_voxels = 10;  ///< smaller clusters are dropped (noise)
    bool isValid(std::string* why) const;
  };

  /// An empty (all unknown) map. Throws std::invalid_argument with the reason if the
  /// configuration is invalid.
  explicit VolumetricMap(const Config& config);
  ~VolumetricMap();
  VolumetricMap(VolumetricMap&&) noexcept;
  VolumetricMap& operator=(VolumetricMap&&) noexcept;
  VolumetricMap(const VolumetricMap&) = delete;
  VolumetricMap& operator=(const VolumetricMap&) = delete;

  const Config& config() const;

  /// Integrates a depth map (CV_32FC1, metres along the optical axis, NaN = none) seen by
  /// camera at T_W_C (optical frame): every stride-th pixel's point is discretised to its
  /// voxel; one ray per distinct end voxel from the camera centre frees the voxels along it
  /// and hits the end voxel (occupied wins over free within one depth map, as in OctoMap's
  /// insertPointCloud). Then updates the frontiers around the changed voxels.
  /// Returns false and leaves the map untouched (naming the problem in *why) for an empty
  /// map, a wrong type or size, an invalid camera or pose, or no valid pixel.
  bool integrateDepth(const cv::Mat& depth_m, const common::PinholeCamera& camera,
                      const common::Transform& T_W_C, IntegrationStats* stats = nullptr,
                      std::string* why = nullptr);

  /// State of the voxel holding p_W (unknown outside the octree's extent, +-6553 m at 0.2 m).
  VoxelState state(const Eigen::Vector3d& p_W) const;
  /// Counts voxels whose centres lie in box (any box, one lookup per voxel; fast inside
  /// config().bbox).
  StateCounts countInBox(const BoundingBox& box) const;
  /// Counts of the exploration box (the box grown to whole voxels).
  StateCounts boxCounts() const;
  /// Known (free or occupied) volume over the box volume, in [0, 1].
  double exploredFraction() const;

  /// True if no voxel on the segment a_W -> b_W is occupied (nor unknown, if
  /// unknown_blocks), the voxel holding b_W excluded (so a frontier or surface voxel can be
  /// the target). Voxel traversal (Amanatides-Woo) in leaf keys. False for points outside
  /// the octree's extent.
  bool isSegmentFree(const Eigen::Vector3d& a_W, const Eigen::Vector3d& b_W,
                     bool unknown_blocks) const;
  /// How many of targets_W are visible from from_W (isSegmentFree to each), for view
  /// sampling ("more than a certain percentage of frontiers in V_i are visible", V.A).
  std::size_t countVisible(const Eigen::Vector3d& from_W,
                           const std::vector<Eigen::Vector3d>& targets_W,
                           bool unknown_blocks) const;
  /// True if a voxel intersecting the sphere (centre_W, radius_m) is occupied (or unknown,
  /// if unknown_is_occupied). Voxels outside the box count by their octree state. True
  /// (conservatively) for a non-finite centre, a radius < 0 or over 1000 voxels, or a sphere
  /// leaving the octree's extent.
  bool isSphereInCollision(const Eigen::Vector3d& centre_W, double radius_m,
                           bool unknown_is_occupied) const;

  /// True if an occupied voxel's centre lies within radius_m of the centre of the voxel
  /// holding p_W (a surface nearby; cheaper than isSphereInCollision: integer offsets, box
  /// voxels read from the dense grid). False for a non-finite p_W, a radius < 0 or over 50
  /// voxels, or p_W outside the octree's extent.
  /// Occupied voxels whose centres lie below min_z_W are not counted (the ground).
  bool isOccupiedNear(const Eigen::Vector3d& p_W, double radius_m,
                      double min_z_W = -std::numeric_limits<double>::infinity()) const;

  /// Number of frontier voxels: free box voxels with an unknown 6-neighbour in the box.
  std::size_t numFrontiers() const;
  /// True if the voxel holding p_W is a frontier voxel (false outside the box).
  bool isFrontier(const Eigen::Vector3d& p_W) const;
  /// Centres of all frontier voxels (box-grid order).
  std::vector<Eigen::Vector3d> frontierVoxels() const;
  /// Frontier clusters (see Config::max_cluster_extent_m), deterministic order (seeds in
  /// box-grid order, z slowest), clusters below min_cluster_voxels dropped.
  std::vector<FrontierCluster> frontierClusters() const;

  /// Re-initialisation after a loop closure (PAPER.md IV.D): resets the map to unknown,
  /// marks the voxels of points_W (deformed surfel positions) occupied, then, from each
  /// keyframe pose T_W_C inside the box, casts rays at twice the resolution (cells of
  /// 2 x 2 x 2 voxels, the octree's second-finest level) to every occupied coarse cell
  /// within max_range_m (and in camera's view if camera is valid), stopping at the first
  /// occupied coarse cell, and sets the voxels of the traversed coarse cells free; occupied
  /// voxels are never overwritten. Non-finite points and poses are skipped.
  ReinitStats reinitialize(const std::vector<Eigen::Vector3d>& points_W,
                           const std::vector<common::Transform>& keyframe_T_W_C,
                           const common::PinholeCamera& camera);

  /// Centres of the occupied leaves (pruned leaves expanded to voxels), optionally only
  /// those in the box.
  std::vector<Eigen::Vector3d> occupiedVoxels(bool box_only) const;

  /// The octree as OctoMap binary data (OcTree::writeBinaryData, what octomap_msgs puts in
  /// Octomap.data with binary = true, id = "OcTree"): free / occupied per leaf.
  std::string toBinary() const;
  /// Replaces the map by OctoMap binary data of an OcTree with the given resolution (must
  /// equal config().resolution_m); rebuilds the box grid and the frontiers. On failure
  /// returns false with the reason and leaves the map unchanged.
  bool fromBinary(const std::string& data, double resolution_m, std::string* why = nullptr);
  /// Saves / loads a .bt file (OcTree::writeBinary format with its header). The save goes
  /// through a temporary file renamed into place (common::writeFileAtomically); a failed
  /// write (a full disk, a missing folder) returns false with the system's reason.
  bool writeFile(const std::string& path, std::string* why = nullptr) const;

  /// Writes the octree with its occupancy probabilities (OctoMap's full .ot format, not the
  /// free / occupied .bt) to path as a checkpoint, through a temporary file renamed into
  /// place (issue 15: a respawned volumetric_node restores it). False with the cause.
  bool writeCheckpoint(const std::string& path, std::string* why = nullptr) const;
  /// Replaces the map by a checkpoint of writeCheckpoint (rebuilds the box grid, the
  /// confirmations and the frontiers). A missing file, another tree type or resolution:
  /// false with the cause, the map unchanged.
  bool readCheckpoint(const std::string& path, std::string* why = nullptr);

  /// Resets to all unknown.
  void clear();
  /// Leaves of the octree (after pruning).
  std::size_t numLeafNodes() const;
  /// Memory used by the octree and the box grid, bytes.
  std::size_t memoryBytes() const;
  /// Centre of the voxel holding p_W.
  Eigen::Vector3d voxelCentre(const Eigen::Vector3d& p_W) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace volumetric
}  // namespace active_mvs
