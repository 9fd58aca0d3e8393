/// \file
/// A configuration q = (x, y, z, yaw) of the vehicle (PAPER.md V.A: the camera's pitch is the
/// rig's, fixed) and the travel time between two of them under the motion limits.
#pragma once

#include <cmath>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace active_mvs {
namespace planning {

/// A position and heading of the vehicle (body yaw about world z, ENU).
struct ViewPose {
  Eigen::Vector3d p_W = Eigen::Vector3d::Zero();
  double yaw_rad = 0.0;
};

/// The paper's speed limits (section VI: 0.5 m/s, 0.25 rad/s). The simulator's reference
/// generator moves along a polyline in (x, y, z, k yaw) with k = max_speed / max_yaw_rate at
/// <= max_speed, so a 90 degree turn takes as long as k pi / 2 = 3.1 m of flight; travel
/// times here use the same metric, so the planner's costs are the times the vehicle flies.
struct MotionLimits {
  double max_speed_m_s = 0.5;
  double max_yaw_rate_rad_s = 0.25;
  /// k = max_speed / max_yaw_rate, metres of flight per radian of yaw.
  double yawScale() const { return max_speed_m_s / max_yaw_rate_rad_s; }
  bool isValid(std::string* why) const;
};

/// a - b wrapped to (-pi, pi].
double angleDifference(double a_rad, double b_rad);

/// q moved d_m along the body's left (+y, the image's -x) at its heading, the heading kept:
/// the sideways shift of a pass across the view (negative: to the right).
ViewPose shiftedLeft(const ViewPose& q, double d_m);

/// Time to move from a to b in a straight line while turning (the 4-D metric above), s.
double travelTime(const ViewPose& a, const ViewPose& b, const MotionLimits& limits);

/// Sum of travelTime over consecutive poses, s.
double travelTime(const std::vector<ViewPose>& path, const MotionLimits& limits);

/// Length of the polyline through the positions, m.
double pathLength(const std::vector<ViewPose>& path);
double pathLength(const std::vector<Eigen::Vector3d>& path_W);

/// The look-around that starts an exploration: the sides of a regular polygon of `sides`
/// corners on a horizontal circle of radius_m around centre_W, each side flown sideways with
/// the camera looking out along the side's normal, turning on the spot at the corners, once
/// around from the heading yaw_rad, then back to the centre with that heading (+2 pi). A
/// sideways move at a constant heading is what MVS needs: the baseline grows across the view
/// along the whole side (2 radius_m sin(pi / sides)) while every image of it sees the same
/// scene; a turn on the spot gives none. Radius 0 is a turn on the spot. The first waypoint
/// is centre_W.
std::vector<ViewPose> lookAroundPolygon(const Eigen::Vector3d& centre_W, double yaw_rad,
                                        double radius_m, int sides);

/// Yaw (about world z) that looks from from_W toward to_W horizontally; fallback_rad when
/// to_W is (nearly) straight above or below.
double yawToward(const Eigen::Vector3d& from_W, const Eigen::Vector3d& to_W, double fallback_rad);

}  // namespace planning
}  // namespace active_mvs
