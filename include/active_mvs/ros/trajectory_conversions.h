/// \file
/// The command/trajectory format (trajectory_msgs/MultiDOFJointTrajectory), its one writer
/// (planner_node) and its one reader (mav_simulator), unit-tested as a round trip
/// (test/unit/ros/test_trajectory_conversions.cpp). Each point's first transform carries
/// the waypoint: translation = body position in the world (ENU, metres), rotation = the
/// body's yaw about world z (no roll or pitch); a first velocity, where given, caps the
/// speed through the waypoint (sim::Waypoint::v_W). Joint name "base_link".
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include <std_msgs/Header.h>
#include <trajectory_msgs/MultiDOFJointTrajectory.h>

#include "active_mvs/planning/view_pose.h"
#include "active_mvs/sim/reference_generator.h"

namespace active_mvs {
namespace ros_conv {

/// The trajectory through path[first], path[first + 1], ... (no velocities: the simulator
/// stops at the last point and sets the speed at corners itself).
trajectory_msgs::MultiDOFJointTrajectory trajectoryFromViewPoses(
    const std::vector<planning::ViewPose>& path, std::size_t first, const std_msgs::Header& header);

/// Waypoints of a trajectory: position and yaw (heading of the rotated body x axis, in
/// (-pi, pi]) of each point's first transform, its first velocity if any. False (reason in
/// *why, which may be null) for an empty trajectory, a point without transforms, a
/// non-finite position or velocity, or a non-finite or zero quaternion. Bounds are checked
/// later by sim::VehicleSimulator::setTrajectory.
bool waypointsFromTrajectory(const trajectory_msgs::MultiDOFJointTrajectory& msg,
                             std::vector<sim::Waypoint>* waypoints, std::string* why);

}  // namespace ros_conv
}  // namespace active_mvs
