#include "active_mvs/ros/planner_server.h"

#include <cmath>
#include <sstream>
#include <stdexcept>

#include <trajectory_msgs/MultiDOFJointTrajectory.h>

#include "active_mvs/MissionStatus.h"
#include "active_mvs/ros/conversions.h"
#include "active_mvs/ros/ros_params.h"

namespace active_mvs {

bool PlannerServer::Config::isValid(std::string* why) const {
  std::ostringstream err;
  std::string sub;
  if (mode != "circular")
    err << "mode must be \"circular\" (the only planner so far), got \"" << mode << "\"";
  else if (!box_min_W.allFinite() || !box_max_W.allFinite() ||
           !(box_min_W.array() < box_max_W.array()).all())
    err << "bounding_box/min must be below bounding_box/max in x, y and z";
  else if (!(start_delay_s >= 0.0))
    err << "start_delay_s must be >= 0";
  else if (!(goal_tolerance_m > 0.0))
    err << "goal_tolerance_m must be > 0";
  else if (!(progress_window_m > 0.0))
    err << "progress_window_m must be > 0";
  else if (!(status_rate_hz > 0.0 && status_rate_hz <= 100.0))
    err << "status_rate_hz must be in (0, 100]";
  else if (!circular.isValid(&sub))
    err << "circular/" << sub;
  if (err.tellp() == 0) return true;
  if (why != nullptr) *why = err.str();
  return false;
}

PlannerServer::PlannerServer(const ros::NodeHandle& nh, const ros::NodeHandle& nh_private)
    : nh_(nh), nh_private_(nh_private) {
  Config& c = config_;
  const ros::NodeHandle& p = nh_private_;
  try {
    ros_params::read(p, "mode", &c.mode);
    // The box from a scene YAML loaded under ~scene (mission.launch), or given directly.
    ros_params::readExplorationBox(p, "bounding_box", &c.box_min_W, &c.box_max_W);
    ros_params::read(p, "start_delay_s", &c.start_delay_s);
    ros_params::read(p, "goal_tolerance_m", &c.goal_tolerance_m);
    ros_params::read(p, "progress_window_m", &c.progress_window_m);
    ros_params::read(p, "status_rate_hz", &c.status_rate_hz);
    ros_params::read(p, "world_frame", &c.world_frame);
    ros_params::read(p, "circular/margin_m", &c.circular.margin_m);
    ros_params::read(p, "circular/height_fractions", &c.circular.height_fractions);
    ros_params::read(p, "circular/squareness", &c.circular.squareness);
    ros_params::read(p, "circular/spacing_m", &c.circular.spacing_m);
  } catch (const std::invalid_argument& e) {
    ROS_FATAL_STREAM("planner_node: " << e.what());
    throw;
  }
  std::string why;
  if (!c.isValid(&why)) {
    ROS_FATAL_STREAM("planner_node: parameter " << why);
    throw std::invalid_argument(why);
  }
  ROS_INFO_STREAM("planner_node: mode " << c.mode << ", box [" << c.box_min_W.transpose()
                                        << "] .. [" << c.box_max_W.transpose() << "] m, "
                                        << c.circular.height_fractions.size() << " rings, margin "
                                        << c.circular.margin_m << " m");
  trajectory_pub_ =
      nh_.advertise<trajectory_msgs::MultiDOFJointTrajectory>("command/trajectory", 2, true);
  status_pub_ = nh_.advertise<MissionStatus>("planner/status", 5, true);
  pose_sub_ = nh_.subscribe("slam/pose", 50, &PlannerServer::poseCallback, this);
  status_timer_ =
      nh_.createTimer(ros::Duration(1.0 / c.status_rate_hz), &PlannerServer::statusTimer, this);
  publishStatus();
}

void PlannerServer::poseCallback(const geometry_msgs::PoseStampedConstPtr& msg) {
  common::Transform T_W_C;
  std::string why;
  if (!ros_conv::transformFromPose(msg->pose, &T_W_C, &why)) {
    ++rejected_poses_;
    ROS_WARN_STREAM_THROTTLE(
        5.0, "planner_node: rejected slam/pose: " << why << " (" << rejected_poses_ << ")");
    return;
  }
  const Eigen::Vector3d p_W = T_W_C.translation();
  last_p_W_ = p_W;
  last_stamp_ = msg->header.stamp;
  if (!have_first_pose_) {
    have_first_pose_ = true;
    first_pose_stamp_ = msg->header.stamp;
  }
  if (state_ == "waiting") {
    if ((msg->header.stamp - first_pose_stamp_).toSec() < config_.start_delay_s) return;
    if (!planAndSend(p_W)) return;
  }
  if (state_ != "flying") return;
  // Progress: the farthest waypoint within reach among the next few.
  const std::size_t look = std::min(path_.size(), progress_ + 12);
  for (std::size_t i = progress_ + 1; i < look; ++i) {
    if ((path_[i].p_W - p_W).norm() < config_.progress_window_m) progress_ = i;
  }
  if (progress_ + 1 >= path_.size() && (path_.back().p_W - p_W).norm() < config_.goal_tolerance_m) {
    state_ = "done";
    done_stamp_ = msg->header.stamp;
    std::ostringstream m;
    m << "circular path flown: " << path_length_m_ << " m in "
      << (msg->header.stamp - command_stamp_).toSec() << " s";
    message_ = m.str();
    ROS_INFO_STREAM("planner_node: " << message_);
    publishStatus();
  }
}

bool PlannerServer::planAndSend(const Eigen::Vector3d& p_W) {
  planning::CircularPlanner planner(config_.circular);
  std::string why;
  if (!planner.plan(Eigen::AlignedBox3d(config_.box_min_W, config_.box_max_W), p_W, &path_, &why)) {
    state_ = "failed";
    message_ = why;
    ROS_ERROR_STREAM("planner_node: " << why);
    publishStatus();
    return false;
  }
  path_length_m_ = planning::CircularPlanner::pathLength(path_);
  trajectory_msgs::MultiDOFJointTrajectory traj;
  traj.header.stamp = last_stamp_;
  traj.header.frame_id = config_.world_frame;
  traj.joint_names.push_back("base_link");
  // The first point is where the vehicle is: skip it, the controller starts from there.
  for (std::size_t i = 1; i < path_.size(); ++i) {
    trajectory_msgs::MultiDOFJointTrajectoryPoint point;
    geometry_msgs::Transform t;
    t.translation.x = path_[i].p_W.x();
    t.translation.y = path_[i].p_W.y();
    t.translation.z = path_[i].p_W.z();
    t.rotation.z = std::sin(0.5 * path_[i].yaw_rad);
    t.rotation.w = std::cos(0.5 * path_[i].yaw_rad);
    point.transforms.push_back(t);
    traj.points.push_back(point);
  }
  trajectory_pub_.publish(traj);
  command_stamp_ = last_stamp_;
  progress_ = 0;
  state_ = "flying";
  std::ostringstream m;
  m << "sent " << traj.points.size() << " waypoints, " << path_length_m_ << " m";
  message_ = m.str();
  ROS_INFO_STREAM("planner_node: " << message_);
  publishStatus();
  return true;
}

void PlannerServer::statusTimer(const ros::TimerEvent&) { publishStatus(); }

void PlannerServer::publishStatus() {
  MissionStatus s;
  s.header.stamp = ros::Time::now();
  s.state = state_;
  s.path_length_m = static_cast<float>(path_length_m_);
  if (state_ == "flying" || state_ == "done")
    s.flight_time_s = static_cast<float>(
        ((state_ == "done" ? done_stamp_ : last_stamp_) - command_stamp_).toSec());
  std::ostringstream m;
  m << message_;
  if (state_ == "flying") m << "; waypoint " << progress_ << " of " << path_.size() - 1;
  if (rejected_poses_ > 0) m << "; rejected poses " << rejected_poses_;
  s.message = m.str();
  status_pub_.publish(s);
}

}  // namespace active_mvs
