/// \file
/// Collision-free paths through the volumetric map (PAPER.md V.A, Algorithm 1 line 4,
/// GetPath): a straight segment when it is free, else OMPL's RRT-Connect in the exploration
/// box with the map as the validity checker (occupied and unknown voxels within the
/// clearance are not free), shortcut-simplified; then sampled into waypoints with the yaw
/// turning toward the next view as the vehicle flies. OMPL stays in the source file.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "active_mvs/planning/view_pose.h"
#include "active_mvs/planning/view_sampling.h"
#include "active_mvs/volumetric/volumetric_map.h"

namespace active_mvs {
namespace planning {

class PathPlanner {
 public:
  struct Config {
    Clearance clearance;
    /// The vehicle is where it is: within this of the start only occupied voxels within
    /// vehicle_radius_m block (the space above, below and behind a vehicle that has not
    /// looked there is unknown, not occupied; and a vehicle that drifted closer to a surface
    /// than the clearance must still be able to leave).
    double start_relax_radius_m = 2.5;
    double vehicle_radius_m = 0.4;    ///< rotor tips 0.32 m (URDF) plus a little
    double check_step_m = 0.2;        ///< spacing of the collision checks along a segment
    double planning_time_s = 0.08;    ///< RRT-Connect budget per query
    double simplify_time_s = 0.02;    ///< shortcutting budget
    double waypoint_spacing_m = 1.0;  ///< spacing of the sampled waypoints
    bool isValid(std::string* why) const;
  };

  explicit PathPlanner(const Config& config);
  const Config& config() const { return config_; }

  /// A collision-free polyline from start_W to goal_W (both included). False, with the
  /// reason, when the goal is not free, the start is blocked even by the relaxed test, or
  /// no path was found within the budget. Deterministic for a given seed only when the
  /// budget is not what stops the search.
  bool plan(const volumetric::VolumetricMap& map, const Eigen::Vector3d& start_W,
            const Eigen::Vector3d& goal_W, std::vector<Eigen::Vector3d>* path_W, std::string* why,
            std::uint64_t seed = 1) const;

  /// The point test the planner uses (start relaxation around relax_centre_W).
  bool isFree(const volumetric::VolumetricMap& map, const Eigen::Vector3d& p_W,
              const Eigen::Vector3d& relax_centre_W) const;
  /// Every check_step_m along a -> b is free (relaxed around relax_centre_W).
  bool isSegmentFree(const volumetric::VolumetricMap& map, const Eigen::Vector3d& a_W,
                     const Eigen::Vector3d& b_W, const Eigen::Vector3d& relax_centre_W) const;
  /// The remaining path from index `from` on is free (relaxed around path_W[from]).
  bool isPathFree(const volumetric::VolumetricMap& map, const std::vector<Eigen::Vector3d>& path_W,
                  std::size_t from = 0) const;
  /// The rest of the path for a vehicle at p_W is free: from p_W to the vertex after the one
  /// nearest it, then on (relaxed around p_W).
  bool isRestFree(const volumetric::VolumetricMap& map, const std::vector<Eigen::Vector3d>& path_W,
                  const Eigen::Vector3d& p_W) const;

  /// Every pose of a pass and every segment between consecutive ones is free (relaxed
  /// around relax_centre_W).
  bool isPassFree(const volumetric::VolumetricMap& map, const std::vector<ViewPose>& pass,
                  const Eigen::Vector3d& relax_centre_W) const;
  /// A pass that MVS can use after arriving at view q: the vehicle keeps q's heading and
  /// flies length_m sideways (along the image's x axis), so that the keyframes after the view,
  /// its depth filter's sources, have a baseline across it; a hold at the view gives them none.
  /// The side toward toward_W first (the left one when toward_W is q), then the other; a side
  /// counts when its whole length is free (relaxed around q). {q, end}, or {q} when neither
  /// side is free or length_m is not > 0.
  std::vector<ViewPose> sidePass(const volumetric::VolumetricMap& map, const ViewPose& q,
                                 double length_m, const Eigen::Vector3d& toward_W) const;

  /// Waypoints along the polyline every waypoint_spacing_m (its vertices kept), the yaw
  /// going from start_yaw to goal_yaw in proportion to the distance flown (the shorter
  /// way round). The first waypoint is the start.
  std::vector<ViewPose> toWaypoints(const std::vector<Eigen::Vector3d>& path_W,
                                    double start_yaw_rad, double goal_yaw_rad) const;
  /// As toWaypoints, but between the start and the goal each waypoint faces look_at_W
  /// (horizontally): the camera stays on the leg's target while the vehicle moves, so the
  /// keyframes along the leg see it across a baseline (MVS needs parallax; a camera turned
  /// along its flight sees its target at the epipole, where depth is worst). Where the
  /// waypoint is nearer look_at_W than min_range_m horizontally (the bearing turns there
  /// faster than the yaw can follow), the interpolated yaw is kept.
  std::vector<ViewPose> toFixatingWaypoints(const std::vector<Eigen::Vector3d>& path_W,
                                            double start_yaw_rad, double goal_yaw_rad,
                                            const Eigen::Vector3d& look_at_W,
                                            double min_range_m) const;

 private:
  Config config_;
};

}  // namespace planning
}  // namespace active_mvs
