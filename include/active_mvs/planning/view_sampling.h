/// \file
/// View sampling for frontier clusters (PAPER.md V.A, Algorithm 1 line 2, GlobalSampling):
/// feasible configurations q = (x, y, z, yaw), the pitch the rig's, from which more than a
/// set share of a cluster's frontier voxels is inside the camera's frustum, within the
/// sensing range and not occluded in the volumetric map. Also the visibility test that
/// the other samplers (inspection views, the baselines) share.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "active_mvs/common/pinhole_camera.h"
#include "active_mvs/common/se3.h"
#include "active_mvs/planning/view_pose.h"
#include "active_mvs/volumetric/volumetric_map.h"

namespace active_mvs {
namespace planning {

/// The forward camera of the vehicle at a configuration: its intrinsics, its pitch and the
/// range within which its depth maps count (the volumetric map's max_range_m).
struct ViewCamera {
  common::PinholeCamera camera = common::PinholeCamera::fromHorizontalFov(752, 480, M_PI / 2);
  double pitch_down_rad = 5.0 * M_PI / 180.0;  ///< the rig's (DESIGN.md: 5 degrees)
  double range_m = 20.0;                       ///< points farther away are not seen
  double border_px = 8.0;                      ///< points this close to the image edge are not
  bool isValid(std::string* why) const;

  /// T_W_C of the camera at q (camera centre at the body position: the mount offset, a few
  /// centimetres, is below the map's resolution).
  common::Transform cameraPose(const ViewPose& q) const;
  /// True if p_W projects into the image from q within range (no occlusion test).
  bool inFrustum(const ViewPose& q, const Eigen::Vector3d& p_W) const;
  /// The same test with T_C_W = cameraPose(q).inverse() computed once, for many points seen
  /// from one pose, and a border of its own (px).
  bool inFrustum(const common::Transform& T_C_W, const Eigen::Vector3d& p_W, double border) const;
};

/// Which free space a vehicle may occupy: inside the box (less the clearance), above a
/// floor, and no occupied or unknown voxel within the clearance ("unknown space is not free").
struct Clearance {
  double radius_m = 0.7;        ///< vehicle radius (0.32 m, URDF) plus a margin for tracking
  double min_altitude_m = 1.0;  ///< above the box floor (the ground), m
  bool isValid(std::string* why) const;
  /// The test itself: inside map.config().bbox shrunk by radius_m (floor raised to
  /// min_altitude_m), and map.isSphereInCollision(p_W, radius_m, unknown counts) false.
  bool isFree(const volumetric::VolumetricMap& map, const Eigen::Vector3d& p_W) const;
};

/// How many of points_W (the voxel centres of a cluster) are seen from q: in the frustum,
/// within range and with no occupied or unknown voxel on the segment (the point's own voxel
/// excluded, so that a frontier or surface voxel can be the target).
std::size_t countSeen(const volumetric::VolumetricMap& map, const ViewCamera& camera,
                      const ViewPose& q, const std::vector<Eigen::Vector3d>& points_W);

/// A sampled view and what it sees of its cluster.
struct ClusterView {
  ViewPose q;
  double seen_fraction = 0.0;  ///< share of the checked frontier voxels seen from q
  /// A view sampled for another cluster that also sees this one (ExplorationPlanner's
  /// shared views, checked on Config::shared_checked_voxels voxels); false: sampled for it.
  bool shared = false;
  /// Of the frontier sample passed to ViewSampler::sample (gain_points_W), the points seen
  /// from q: how much of the whole frontier the view would resolve (0 without a sample).
  std::size_t gain = 0;
};

/// Why candidates of view sampling were dropped (summed over clusters in a global step).
struct SamplingStats {
  std::size_t candidates = 0;  ///< candidate configurations drawn
  std::size_t not_free = 0;    ///< outside the box or without clearance in known free space
  std::size_t too_little_seen = 0;  ///< free, but seeing at most min_seen_fraction of the cluster
  SamplingStats& operator+=(const SamplingStats& o) {
    candidates += o.candidates;
    not_free += o.not_free;
    too_little_seen += o.too_little_seen;
    return *this;
  }
};

class ViewSampler {
 public:
  struct Config {
    ViewCamera camera;
    Clearance clearance;
    /// Candidate positions: at a horizontal distance in [min, max] from the cluster centroid,
    /// on the side the frontier faces away from (its normal points into the unknown), at a
    /// height within +- height_spread_m of the centroid's. With `nearer` (sample()), at
    /// near_distance_m .. min_distance_m instead: ExplorationPlanner samples there when no
    /// cluster has a view at the working distance (a small building in a small box).
    double min_distance_m = 6.0;
    double max_distance_m = 18.0;
    double near_distance_m = 3.0;
    double height_spread_m = 3.0;
    /// A cluster whose unknown lies below it (normal_W.z() < -0.5: the frontier over a roof
    /// or a ledge, known from beside) is seen from above instead: the candidate's height over
    /// the centroid is drawn so that the camera sees it from look_down_min_rad below the
    /// horizon (MVS matches a surface seen at up to 90 degrees less this of incidence) to its
    /// image's lowest rows (pitch_down + half the vertical field of view, less a tenth of it).
    /// A view at the cluster's own height sees a roof edge-on, where MVS gives no depth and
    /// its frontier re-forms. 0: the height spread for every cluster.
    double look_down_min_rad = 20.0 * M_PI / 180.0;
    /// Half-angle of the cone around the direction opposite to the cluster normal from
    /// which most candidates come; the rest come from all around.
    double cone_half_angle_rad = 70.0 * M_PI / 180.0;
    double cone_share = 0.75;
    int candidates_per_cluster = 30;
    /// A view is kept if it sees more than this share of the cluster (PAPER.md V.A).
    double min_seen_fraction = 0.3;
    int max_views_per_cluster = 4;  ///< the best ones, by gain, then by seen share
    int max_checked_voxels = 24;    ///< frontier voxels ray cast per candidate
    bool isValid(std::string* why) const;
  };

  explicit ViewSampler(const Config& config) : config_(config) {}
  const Config& config() const { return config_; }

  /// Views of `cluster` (best first), at most max_views_per_cluster; empty if none is
  /// feasible. Deterministic for a seed. With gain_points_W (a sample of the whole frontier
  /// that counts), the feasible views are ranked by how many of those points they see
  /// (ClusterView::gain), then by the share of their own cluster seen: of the views that
  /// cover the cluster, the ones that resolve the most of the rest of the frontier too.
  /// nearer: at near_distance_m .. min_distance_m instead of min .. max_distance_m.
  std::vector<ClusterView> sample(const volumetric::VolumetricMap& map,
                                  const volumetric::FrontierCluster& cluster, std::uint64_t seed,
                                  SamplingStats* stats = nullptr,
                                  const std::vector<Eigen::Vector3d>* gain_points_W = nullptr,
                                  bool nearer = false) const;

 private:
  Config config_;
};

/// At most max_count of points, evenly spread over the list (all if fewer).
std::vector<Eigen::Vector3d> subsample(const std::vector<Eigen::Vector3d>& points,
                                       std::size_t max_count);

}  // namespace planning
}  // namespace active_mvs
