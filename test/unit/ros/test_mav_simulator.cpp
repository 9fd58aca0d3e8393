#include <cmath>
#include <limits>

#include <gtest/gtest.h>

#include "active_mvs/ros/mav_simulator.h"

namespace {

trajectory_msgs::MultiDOFJointTrajectoryPoint point(double x, double y, double z, double yaw) {
  trajectory_msgs::MultiDOFJointTrajectoryPoint p;
  geometry_msgs::Transform t;
  t.translation.x = x;
  t.translation.y = y;
  t.translation.z = z;
  t.rotation.z = std::sin(0.5 * yaw);
  t.rotation.w = std::cos(0.5 * yaw);
  p.transforms.push_back(t);
  return p;
}

TEST(MavSimulatorConversion, WaypointsFromTrajectory) {
  trajectory_msgs::MultiDOFJointTrajectory msg;
  msg.points.push_back(point(1, 2, 3, 0.5));
  msg.points.push_back(point(4, 5, 6, -2.0));
  geometry_msgs::Twist v;
  v.linear.x = 0.2;
  msg.points.back().velocities.push_back(v);
  std::vector<active_mvs::sim::Waypoint> waypoints;
  std::string why;
  ASSERT_TRUE(active_mvs::waypointsFromTrajectory(msg, &waypoints, &why)) << why;
  ASSERT_EQ(waypoints.size(), 2u);
  EXPECT_EQ(waypoints[0].p_W, Eigen::Vector3d(1, 2, 3));
  EXPECT_NEAR(waypoints[0].yaw_rad, 0.5, 1e-12);
  EXPECT_FALSE(waypoints[0].has_velocity);
  EXPECT_NEAR(waypoints[1].yaw_rad, -2.0, 1e-12);
  EXPECT_TRUE(waypoints[1].has_velocity);
  EXPECT_DOUBLE_EQ(waypoints[1].v_W.x(), 0.2);
}

TEST(MavSimulatorConversion, RejectsBadTrajectories) {
  std::vector<active_mvs::sim::Waypoint> waypoints;
  std::string why;
  trajectory_msgs::MultiDOFJointTrajectory msg;
  EXPECT_FALSE(active_mvs::waypointsFromTrajectory(msg, &waypoints, &why));
  EXPECT_NE(why.find("empty"), std::string::npos) << why;

  msg.points.push_back(point(1, 2, 3, 0.5));
  msg.points.push_back(trajectory_msgs::MultiDOFJointTrajectoryPoint());
  EXPECT_FALSE(active_mvs::waypointsFromTrajectory(msg, &waypoints, &why));
  EXPECT_NE(why.find("point 1"), std::string::npos) << why;

  msg.points[1] = point(std::numeric_limits<double>::quiet_NaN(), 0, 0, 0);
  EXPECT_FALSE(active_mvs::waypointsFromTrajectory(msg, &waypoints, &why));
  EXPECT_NE(why.find("non-finite position"), std::string::npos) << why;

  msg.points[1] = point(0, 0, 0, 0);
  msg.points[1].transforms[0].rotation.w = 0.0;
  EXPECT_FALSE(active_mvs::waypointsFromTrajectory(msg, &waypoints, &why));
  EXPECT_NE(why.find("quaternion"), std::string::npos) << why;
}

TEST(MavSimulatorConfig, MotionBlurIsOffByDefaultAndItsParametersAreChecked) {
  active_mvs::MavSimulatorServer::Config c;
  c.scene_path = "scene.yaml";  // only the paths have no default
  c.urdf_path = "vehicle.urdf";
  std::string why;
  EXPECT_EQ(c.motion_blur_exposure_s, 0.0);
  EXPECT_TRUE(c.isValid(&why)) << why;
  c.motion_blur_exposure_s = 0.01;
  EXPECT_TRUE(c.isValid(&why)) << why;
  c.motion_blur_exposure_s = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(c.isValid(&why));
  EXPECT_NE(why.find("motion_blur/exposure_s"), std::string::npos) << why;
  c.motion_blur_exposure_s = 0.01;
  c.motion_blur_samples = 1;
  EXPECT_FALSE(c.isValid(&why));
  EXPECT_NE(why.find("motion_blur/samples"), std::string::npos) << why;
}

}  // namespace
