/// \file
/// The exploring half of the paper's planner (PAPER.md V.A and the loop of Algorithm 1):
/// frontier clusters of the volumetric map, views sampled per cluster, a GTSP coverage tour
/// of the clusters from q_curr (travel-time costs), q_NBV = the tour's first view, and a
/// collision-free path to it. ExplorationPlanner also keeps the loop's state: when to
/// re-plan the path (every theta_time of flight, the slot where part 2's local inspection
/// path goes) and when to re-plan globally (q_NBV reached, its cluster seen, the path
/// blocked), and which frontier regions have been given up on.
#pragma once

#include <cstdint>
#include <string>
#include <unordered_map>
#include <vector>

#include <Eigen/Core>

#include "active_mvs/planning/path_planner.h"
#include "active_mvs/planning/view_pose.h"
#include "active_mvs/planning/view_sampling.h"
#include "active_mvs/volumetric/volumetric_map.h"

namespace active_mvs {
namespace planning {

/// How a global planning step ended.
enum class GlobalPlanStatus {
  kPlanned,     ///< q_NBV and a path to it
  kNoFrontier,  ///< no frontier cluster (of the minimum size, not given up on) is left
  kNoView,      ///< clusters remain, but none can be seen from feasible free space
  kNoPath,      ///< views exist, but no collision-free path reaches any tried one
  kInvalid,     ///< the current configuration is not finite
};
const char* toString(GlobalPlanStatus status);

/// Why the loop wants a new plan.
enum class ReplanReason {
  kNone,
  kNoPlan,       ///< nothing planned yet, or the last attempt failed
  kReached,      ///< q_NBV reached
  kTargetSeen,   ///< the target cluster is no longer (mostly) frontier
  kPathBlocked,  ///< the rest of the path crosses occupied or unknown space now
  kPeriodic,     ///< theta_time of flight since the last plan: re-plan the path to q_NBV
};
const char* toString(ReplanReason reason);

/// What one global step produced (the markers and the benchmark read the parts).
struct GlobalPlan {
  GlobalPlanStatus status = GlobalPlanStatus::kInvalid;
  std::string message;
  ViewPose q_nbv;
  int target_cluster = -1;                            ///< index into clusters
  std::vector<volumetric::FrontierCluster> clusters;  ///< considered (size, give-ups filtered)
  std::vector<std::vector<ClusterView>> views;        ///< per cluster (may be empty)
  std::vector<ViewPose> tour;                         ///< q_curr, then one view per cluster
  std::vector<Eigen::Vector3d> path_W;                ///< q_curr -> q_NBV
  std::vector<ViewPose> waypoints;                    ///< path_W sampled, with yaw
  std::size_t clusters_total = 0;                     ///< from the map
  std::size_t clusters_given_up = 0;                  ///< ignored: visited too often
  std::size_t clusters_off_surface = 0;  ///< ignored: no surface near (Config::surface_distance_m)
  std::size_t voxels_exhausted = 0;                   ///< frontier voxels dropped as unclearable
  SamplingStats sampling;        ///< why candidate views were dropped
  std::size_t views_shared = 0;  ///< views added to other clusters' sets (Config::max_shared_views)
  double tour_time_s = 0.0;                           ///< GTSP cost of the tour
  std::int64_t gtsp_iterations = 0;                   ///< LNS iterations the GTSP ran
  struct Timing {
    double clusters_s = 0.0, sampling_s = 0.0, sharing_s = 0.0, gtsp_s = 0.0, path_s = 0.0,
           total_s = 0.0;
  } timing;
};

class ExplorationPlanner {
 public:
  struct Config {
    ViewSampler::Config sampling;
    PathPlanner::Config paths;
    MotionLimits motion;
    std::size_t min_cluster_voxels = 30;  ///< smaller clusters are ignored (noise)
    /// Surface frontiers (after Song and Jo's surface-based exploration, PAPER.md [23]): a
    /// cluster counts only if at least min_surface_voxels of its voxels (of up to 64 checked,
    /// evenly spread) have an occupied voxel within surface_distance_m: the edge of a seen
    /// surface (the structure's or the ground's), or the shadow a surface casts. A frontier
    /// far from every surface borders empty air: the structure stands on the ground, so
    /// whatever of it is still unseen is reached by the frontiers along the surfaces seen
    /// so far (the structure's and the ground's). 0 counts every frontier (plain frontier
    /// exploration of the whole box).
    double surface_distance_m = 0.6;
    std::size_t min_surface_voxels = 3;
    /// Occupied voxels within this height above the box floor are the ground, not a surface
    /// of the structure, for the surface test: a frontier beside nothing but the ground is
    /// the edge of a patch of ground MVS has not resolved (far, oblique, weakly textured),
    /// and it cannot hide the structure, which rises above the ground where it would be a
    /// surface above the band. The band counts as surface until a first occupied voxel
    /// above it is in the map (the structure not yet in view: the ground leads to it).
    /// 0: the ground counts as surface.
    double ground_band_m = 0.4;
    /// GTSP per global step: gtsp_iterations LNS iterations (a tour that does not depend
    /// on the machine's speed or load, so that a mission is reproducible), stopped earlier
    /// only by the gtsp_time_s deadline; 0 iterations: the deadline alone stops it.
    std::int64_t gtsp_iterations = 150;
    double gtsp_time_s = 0.5;
    int max_path_attempts = 4;            ///< tour views tried in order for a path
    /// A view covers every cluster of which it sees more than the sampler's
    /// min_seen_fraction, not only the one it was sampled for: it joins those clusters' view
    /// sets too (at most max_shared_views per cluster, the best seen first), so that the tour
    /// can cover neighbouring clusters with one view instead of a stop at each. 0 turns this
    /// off. shared_checked_voxels: frontier voxels ray cast per (view, cluster) pair.
    int max_shared_views = 4;
    int shared_checked_voxels = 12;
    /// Views ranked by gain (ViewSampler::sample): a sample of gain_points frontier voxels,
    /// evenly spread over all clusters that count, is ray cast from every feasible view; the
    /// views a cluster's set keeps are those that see the most of it. 0: ranked by the
    /// share of their own cluster seen only.
    int gain_points = 400;
    /// A region is given up on after max_visits arrivals at views of clusters whose
    /// centroids lie within visit_radius_m of each other while it stayed frontier
    /// (a frontier that the sensor cannot clear: sky seen by MVS, a gap under an eave).
    double visit_radius_m = 2.0;
    int max_visits = 2;
    /// A frontier voxel that was in view (frustum, range, clear line of sight) from
    /// max_observations distinct configurations and is still frontier is exhausted: the
    /// sensor cannot clear it (the sky in MVS depth maps, which have no depth there) and it
    /// no longer counts. Configurations count as distinct when observe_min_move_m or
    /// observe_min_turn_rad apart. 0 turns this off.
    int max_observations = 3;
    double observe_min_move_m = 1.0;
    double observe_min_turn_rad = 0.5;
    /// The loop: re-plan the path to q_NBV after theta_time_s of flight (PAPER.md's
    /// theta_time); q_NBV counts as reached within reach_tolerance_m and
    /// reach_tolerance_yaw_rad; its cluster counts as seen when less than seen_share of
    /// its voxels are still frontier.
    double theta_time_s = 10.0;
    double reach_tolerance_m = 0.6;
    double reach_tolerance_yaw_rad = 0.35;
    double seen_share = 0.3;
    /// The legs to q_NBV face the target cluster's centroid as they fly
    /// (PathPlanner::toFixatingWaypoints: parallax on the target for MVS) instead of turning
    /// from the start's yaw to q_NBV's in proportion to the distance flown. Off by default:
    /// with REMODE it mapped less and sooner exhausted the frontier (docs/mission.md).
    bool fixate_legs = false;
    std::uint64_t seed = 1;
    /// Threads for the cluster tests and the view sampling (clusters are independent; the
    /// result does not depend on the count).
    int num_threads = 2;
    bool isValid(std::string* why) const;
  };

  /// Throws std::invalid_argument naming a bad field.
  explicit ExplorationPlanner(const Config& config);
  const Config& config() const { return config_; }
  const PathPlanner& pathPlanner() const { return paths_; }
  const ViewSampler& sampler() const { return sampler_; }

  /// Algorithm 1 lines 1-4 on the current map from q_curr. On kPlanned the plan becomes
  /// the loop's current one (stamped now_s); otherwise the loop has no plan.
  GlobalPlan planGlobal(const volumetric::VolumetricMap& map, const ViewPose& q_curr, double now_s);

  /// Re-plans only the path from q_curr to the current q_NBV (the local slot). False (and
  /// the loop drops its plan) when no path is found.
  bool replanPath(const volumetric::VolumetricMap& map, const ViewPose& q_curr, double now_s,
                  std::string* why);

  /// Puts a local path from q_curr to the current q_NBV in the slot (part 2's inspection
  /// path xi*_local): the loop flies and checks it as it would the global path, and the
  /// next periodic re-plan comes theta_time after now_s. False when there is no plan or the
  /// path does not end at q_NBV.
  bool setLocalPath(const std::vector<Eigen::Vector3d>& path_W,
                    const std::vector<ViewPose>& waypoints, double now_s);

  /// What the loop should do now (kNone: keep flying the current path). With
  /// target_seen_ends_path false, a seen target cluster does not end the path (part 2 flies
  /// an inspection path to q_NBV to its end, as Algorithm 1's inner loop does).
  ReplanReason check(const volumetric::VolumetricMap& map, const ViewPose& q_curr, double now_s,
                     bool target_seen_ends_path = true) const;

  /// Counts one observation of every frontier voxel in view from q (the camera there, with
  /// a clear line of sight), if q is distinct enough from the last observing configuration.
  /// Returns the number of voxels counted (0 when skipped).
  std::size_t observe(const volumetric::VolumetricMap& map, const ViewPose& q);
  /// Frontier voxels exhausted so far (observed max_observations times, still frontier when
  /// last seen).
  std::size_t exhaustedVoxels() const;

  /// Records that q_NBV was reached (its region counts one visit) and drops the plan.
  void noteReached();
  /// Drops the current plan (e.g. after a failure).
  void dropPlan() { has_plan_ = false; }

  bool hasPlan() const { return has_plan_; }
  const GlobalPlan& currentPlan() const { return plan_; }
  /// Share of the voxels that are still frontier voxels (VolumetricMap::isFrontier).
  static double frontierShare(const volumetric::VolumetricMap& map,
                              const std::vector<Eigen::Vector3d>& voxels_W);
  /// How many regions have been given up on.
  std::size_t regionsGivenUp() const;
  /// The loop's collision-free path from q_curr to goal (PathPlanner::plan with Config::seed),
  /// for the paths the node flies outside a plan (on along the tour, home).
  bool pathTo(const volumetric::VolumetricMap& map, const ViewPose& q_curr, const ViewPose& goal,
              std::vector<Eigen::Vector3d>* path_W, std::string* why) const;

 private:
  /// The waypoints of plan's path from q_curr (Config::fixate_legs).
  std::vector<ViewPose> legWaypoints(const GlobalPlan& plan, const ViewPose& q_curr) const;
  bool givenUp(const Eigen::Vector3d& centroid_W) const;
  /// Config::surface_distance_m's test.
  bool nearSurface(const volumetric::VolumetricMap& map, const volumetric::FrontierCluster& cluster,
                   double min_z_W) const;
  /// The lowest height a surface voxel may have for nearSurface: above the ground band
  /// once structure_seen_ (which it updates), else the floor.
  double surfaceMinZ(const volumetric::VolumetricMap& map);
  /// Adds to each cluster's view set the views of other clusters that see it
  /// (Config::max_shared_views); returns how many were added.
  std::size_t shareViews(const volumetric::VolumetricMap& map, GlobalPlan* plan) const;
  void visit(const Eigen::Vector3d& centroid_W);

  Config config_;
  ViewSampler sampler_;
  PathPlanner paths_;
  std::uint64_t steps_ = 0;
  bool structure_seen_ = false;  ///< an occupied voxel above the ground band was in a map
  bool has_plan_ = false;
  GlobalPlan plan_;
  double plan_time_s_ = 0.0;
  struct Region {
    Eigen::Vector3d centroid_W;
    int visits = 0;
  };
  std::vector<Region> regions_;
  /// Observations per frontier voxel (key: voxel indices packed), and the last observer.
  std::unordered_map<std::uint64_t, int> observations_;
  bool have_observer_ = false;
  ViewPose last_observer_;
  std::uint64_t voxelKey(const volumetric::VolumetricMap& map, const Eigen::Vector3d& p_W) const;
  bool exhausted(const volumetric::VolumetricMap& map, const Eigen::Vector3d& p_W) const;
};

}  // namespace planning
}  // namespace active_mvs
