// The command/trajectory format: planner_node's writer and mav_simulator's reader.
#include <cmath>
#include <limits>

#include <gtest/gtest.h>

#include "active_mvs/ros/trajectory_conversions.h"

namespace rc = active_mvs::ros_conv;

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

// a - b wrapped to (-pi, pi].
double wrapped(double a, double b) { return std::remainder(a - b, 2.0 * M_PI); }

TEST(TrajectoryConversion, RoundTripKeepsPositionsAndYaws) {
  std::vector<active_mvs::planning::ViewPose> path;
  for (int i = 0; i < 9; ++i) {
    // Yaws over more than a turn, of both signs.
    path.push_back({Eigen::Vector3d(0.5 * i, -1.25 * i, 2.0 + 0.1 * i), -4.0 + i});
  }
  // The +-pi seam.
  path.push_back({Eigen::Vector3d(1, 2, 3), M_PI});
  path.push_back({Eigen::Vector3d(1, 2, 3), -M_PI});
  std_msgs::Header header;
  header.frame_id = "world";
  header.stamp = ros::Time(12.5);
  const auto msg = rc::trajectoryFromViewPoses(path, 1, header);
  EXPECT_EQ(msg.header.frame_id, "world");
  EXPECT_EQ(msg.header.stamp, ros::Time(12.5));
  ASSERT_EQ(msg.joint_names.size(), 1u);
  EXPECT_EQ(msg.joint_names[0], "base_link");
  std::vector<active_mvs::sim::Waypoint> waypoints;
  std::string why;
  ASSERT_TRUE(rc::waypointsFromTrajectory(msg, &waypoints, &why)) << why;
  ASSERT_EQ(waypoints.size(), path.size() - 1);  // path[0] skipped
  for (std::size_t i = 0; i < waypoints.size(); ++i) {
    EXPECT_EQ(waypoints[i].p_W, path[i + 1].p_W) << i;
    EXPECT_NEAR(wrapped(waypoints[i].yaw_rad, path[i + 1].yaw_rad), 0.0, 1e-12) << i;
    EXPECT_GT(waypoints[i].yaw_rad, -M_PI - 1e-12);
    EXPECT_LE(waypoints[i].yaw_rad, M_PI + 1e-12);
    EXPECT_FALSE(waypoints[i].has_velocity);
  }
  // A start past the end writes no point, which the reader rejects.
  EXPECT_TRUE(rc::trajectoryFromViewPoses(path, path.size(), header).points.empty());
}

TEST(TrajectoryConversion, WaypointsFromTrajectory) {
  trajectory_msgs::MultiDOFJointTrajectory msg;
  msg.points.push_back(point(1, 2, 3, 0.5));
  msg.points.push_back(point(4, 5, 6, -2.0));
  geometry_msgs::Twist v;
  v.linear.x = 0.2;
  msg.points.back().velocities.push_back(v);
  std::vector<active_mvs::sim::Waypoint> waypoints;
  std::string why;
  ASSERT_TRUE(rc::waypointsFromTrajectory(msg, &waypoints, &why)) << why;
  ASSERT_EQ(waypoints.size(), 2u);
  EXPECT_EQ(waypoints[0].p_W, Eigen::Vector3d(1, 2, 3));
  EXPECT_NEAR(waypoints[0].yaw_rad, 0.5, 1e-12);
  EXPECT_FALSE(waypoints[0].has_velocity);
  EXPECT_NEAR(waypoints[1].yaw_rad, -2.0, 1e-12);
  EXPECT_TRUE(waypoints[1].has_velocity);
  EXPECT_DOUBLE_EQ(waypoints[1].v_W.x(), 0.2);
}

TEST(TrajectoryConversion, RejectsBadTrajectories) {
  std::vector<active_mvs::sim::Waypoint> waypoints;
  std::string why;
  trajectory_msgs::MultiDOFJointTrajectory msg;
  EXPECT_FALSE(rc::waypointsFromTrajectory(msg, &waypoints, &why));
  EXPECT_NE(why.find("empty"), std::string::npos) << why;
  EXPECT_FALSE(rc::waypointsFromTrajectory(msg, &waypoints, nullptr));  // null why tolerated

  msg.points.push_back(point(1, 2, 3, 0.5));
  msg.points.push_back(trajectory_msgs::MultiDOFJointTrajectoryPoint());
  EXPECT_FALSE(rc::waypointsFromTrajectory(msg, &waypoints, &why));
  EXPECT_NE(why.find("point 1"), std::string::npos) << why;

  msg.points[1] = point(std::numeric_limits<double>::quiet_NaN(), 0, 0, 0);
  EXPECT_FALSE(rc::waypointsFromTrajectory(msg, &waypoints, &why));
  EXPECT_NE(why.find("non-finite position"), std::string::npos) << why;

  msg.points[1] = point(0, 0, 0, 0);
  msg.points[1].transforms[0].rotation.w = 0.0;
  EXPECT_FALSE(rc::waypointsFromTrajectory(msg, &waypoints, &why));
  EXPECT_NE(why.find("quaternion"), std::string::npos) << why;

  msg.points[1] = point(0, 0, 0, 0);
  geometry_msgs::Twist v;
  v.linear.y = std::numeric_limits<double>::infinity();
  msg.points[1].velocities.push_back(v);
  EXPECT_FALSE(rc::waypointsFromTrajectory(msg, &waypoints, &why));
  EXPECT_NE(why.find("non-finite velocity"), std::string::npos) << why;
}

}  // namespace
