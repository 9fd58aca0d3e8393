#include "active_mvs/ros/trajectory_conversions.h"

#include <cmath>

#include <Eigen/Geometry>

namespace active_mvs {
namespace ros_conv {

namespace {

// Heading of the body x axis rotated by q (yaw about world z; roll and pitch ignored).
double yawOfQuaternion(const Eigen::Quaterniond& q) {
  const Eigen::Vector3d x = q * Eigen::Vector3d::UnitX();
  return std::atan2(x.y(), x.x());
}

bool fail(std::string* why, std::size_t point, const std::string& reason) {
  if (why != nullptr) *why = "point " + std::to_string(point) + " " + reason;
  return false;
}

}  // namespace

trajectory_msgs::MultiDOFJointTrajectory trajectoryFromViewPoses(
    const std::vector<planning::ViewPose>& path, std::size_t first,
    const std_msgs::Header& header) {
  trajectory_msgs::MultiDOFJointTrajectory traj;
  traj.header = header;
  traj.joint_names.push_back("base_link");
  for (std::size_t i = first; i < path.size(); ++i) {
    geometry_msgs::Transform t;
    t.translation.x = path[i].p_W.x();
    t.translation.y = path[i].p_W.y();
    t.translation.z = path[i].p_W.z();
    const Eigen::Quaterniond q(Eigen::AngleAxisd(path[i].yaw_rad, Eigen::Vector3d::UnitZ()));
    t.rotation.x = q.x();
    t.rotation.y = q.y();
    t.rotation.z = q.z();
    t.rotation.w = q.w();
    trajectory_msgs::MultiDOFJointTrajectoryPoint point;
    point.transforms.push_back(t);
    traj.points.push_back(point);
  }
  return traj;
}

bool waypointsFromTrajectory(const trajectory_msgs::MultiDOFJointTrajectory& msg,
                             std::vector<sim::Waypoint>* waypoints, std::string* why) {
  waypoints->clear();
  if (msg.points.empty()) {
    if (why != nullptr) *why = "empty trajectory (no points)";
    return false;
  }
  for (std::size_t i = 0; i < msg.points.size(); ++i) {
    const trajectory_msgs::MultiDOFJointTrajectoryPoint& point = msg.points[i];
    if (point.transforms.empty()) return fail(why, i, "has no transform");
    const geometry_msgs::Transform& tf = point.transforms[0];
    sim::Waypoint w;
    w.p_W = Eigen::Vector3d(tf.translation.x, tf.translation.y, tf.translation.z);
    const Eigen::Quaterniond q(tf.rotation.w, tf.rotation.x, tf.rotation.y, tf.rotation.z);
    if (!w.p_W.allFinite()) return fail(why, i, "has a non-finite position");
    if (!q.coeffs().allFinite() || q.norm() < 1e-6)
      return fail(why, i, "has a non-finite or zero quaternion");
    w.yaw_rad = yawOfQuaternion(q.normalized());
    if (!point.velocities.empty()) {
      const geometry_msgs::Vector3& v = point.velocities[0].linear;
      w.has_velocity = true;
      w.v_W = Eigen::Vector3d(v.x, v.y, v.z);
      if (!w.v_W.allFinite()) return fail(why, i, "has a non-finite velocity");
    }
    waypoints->push_back(w);
  }
  return true;
}

}  // namespace ros_conv
}  // namespace active_mvs
