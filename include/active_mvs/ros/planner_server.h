/// \file
/// PlannerServer: planner_node. So far the paper's "Circular" baseline
/// (planning::CircularPlanner): once the pipeline runs, it sends the rings around the
/// exploration box as one command/trajectory, follows the vehicle along it on slam/pose and
/// says "done" on planner/status at the end. The paper's planner (GTSP coverage, inspection,
/// CMA-ES) comes later under mode "ours".
///
/// Subscribes: `slam/pose` (PoseStamped, T_world_camera).
/// Publishes:  `command/trajectory` (MultiDOFJointTrajectory), `planner/status`
///             (MissionStatus, latched: waiting / flying / done / failed).
#pragma once

#include <string>
#include <vector>

#include <geometry_msgs/PoseStamped.h>
#include <ros/ros.h>

#include "active_mvs/planning/circular_planner.h"

namespace active_mvs {

class PlannerServer {
 public:
  struct Config {
    std::string mode = "circular";
    /// The exploration box (the scene's bounding_box, world frame).
    Eigen::Vector3d box_min_W = Eigen::Vector3d(-10, -10, 0);
    Eigen::Vector3d box_max_W = Eigen::Vector3d(10, 10, 10);
    double start_delay_s = 2.0;      ///< sim s after the first pose before the first command
    double goal_tolerance_m = 0.6;   ///< done within this of the last waypoint (camera position)
    double progress_window_m = 2.5;  ///< a waypoint counts as passed this close
    double status_rate_hz = 1.0;
    std::string world_frame = "world";
    planning::CircularPlanner::Config circular;
    bool isValid(std::string* why) const;
  };

  /// Loads and checks the parameters; throws std::invalid_argument naming a bad one.
  PlannerServer(const ros::NodeHandle& nh, const ros::NodeHandle& nh_private);

 private:
  void poseCallback(const geometry_msgs::PoseStampedConstPtr& msg);
  void statusTimer(const ros::TimerEvent&);
  void publishStatus();
  bool planAndSend(const Eigen::Vector3d& p_W);

  ros::NodeHandle nh_, nh_private_;
  Config config_;
  ros::Subscriber pose_sub_;
  ros::Publisher trajectory_pub_, status_pub_;
  ros::Timer status_timer_;

  std::string state_ = "waiting";
  std::string message_;
  std::vector<planning::ViewPose> path_;
  double path_length_m_ = 0.0;
  std::size_t progress_ = 0;  ///< index of the last waypoint passed
  bool have_first_pose_ = false;
  ros::Time first_pose_stamp_, command_stamp_, last_stamp_, done_stamp_;
  Eigen::Vector3d last_p_W_ = Eigen::Vector3d::Zero();
  std::uint64_t rejected_poses_ = 0;
};

}  // namespace active_mvs
