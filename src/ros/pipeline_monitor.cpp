#include "active_mvs/ros/pipeline_monitor.h"

#include <sstream>
#include <stdexcept>

#include "active_mvs/MissionStatus.h"
#include "active_mvs/common/validation.h"
#include "active_mvs/ros/conversions.h"
#include "active_mvs/ros/log_throttle.h"
#include "active_mvs/ros/ros_params.h"

namespace active_mvs {

namespace {

// Checks an image against a camera: same size, non-empty data of the right length.
bool imageMatchesCamera(const sensor_msgs::Image& image, const common::PinholeCamera& camera,
                        const char* what, std::string* why) {
  if (static_cast<int>(image.width) != camera.width() ||
      static_cast<int>(image.height) != camera.height()) {
    std::ostringstream err;
    err << what << " is " << image.width << "x" << image.height << " but camera_info says "
        << camera.width() << "x" << camera.height();
    *why = err.str();
    return false;
  }
  if (image.step < image.width || image.data.size() != static_cast<size_t>(image.step) * image.height) {
    *why = std::string(what) + " data size does not match step x height";
    return false;
  }
  return true;
}

}  // namespace

bool PipelineMonitorServer::Config::isValid(std::string* why) const {
  if (!(publish_rate_hz > 0.0 && publish_rate_hz <= 1000.0))
    return common::invalid(
        why, "publish_rate_hz must be in (0, 1000], got " + std::to_string(publish_rate_hz));
  return true;
}

PipelineMonitorServer::PipelineMonitorServer(const ros::NodeHandle& nh,
                                             const ros::NodeHandle& nh_private)
    : nh_(nh), nh_private_(nh_private) {
  std::string why;
  try {
    ros_params::read(nh_private_, "publish_rate_hz", &config_.publish_rate_hz);
    ros_params::rejectUnknown(nh_private_);
  } catch (const std::invalid_argument& ex) {
    ROS_FATAL_STREAM("pipeline_monitor: " << ex.what());
    throw;
  }
  if (!config_.isValid(&why)) {
    ROS_FATAL_STREAM("pipeline_monitor: invalid parameter: " << why);
    throw std::invalid_argument(why);
  }
  ROS_INFO_STREAM("pipeline_monitor: publish_rate_hz=" << config_.publish_rate_hz);
  keyframe_sub_ = nh_.subscribe("slam/keyframe", 10, &PipelineMonitorServer::keyframeCallback, this);
  depth_sub_ = nh_.subscribe("depth/depth_map", 10, &PipelineMonitorServer::depthMapCallback, this);
  status_pub_ = nh_.advertise<MissionStatus>("monitor/status", 10, true);
  timer_ = nh_.createTimer(ros::Duration(1.0 / config_.publish_rate_hz),
                           &PipelineMonitorServer::publishStatus, this);
}

void PipelineMonitorServer::keyframeCallback(const KeyframeConstPtr& msg) {
  common::PinholeCamera camera;
  common::Transform T_W_C;
  std::string why;
  if (!ros_conv::cameraFromCameraInfo(msg->camera_info, &camera, &why) ||
      !imageMatchesCamera(msg->image, camera, "keyframe image", &why) ||
      !ros_conv::transformFromPose(msg->pose, &T_W_C, &why) ||
      msg->covisible_ids.size() != msg->covisible_weights.size()) {
    if (why.empty()) why = "covisible_ids and covisible_weights differ in length";
    ++rejected_;
    last_rejection_ = "keyframe " + std::to_string(msg->id) + ": " + why;
    AMVS_WARN_STREAM_THROTTLE(
        1.0, "pipeline_monitor: rejected " << last_rejection_ << " (" << rejected_ << " rejected)");
    return;
  }
  ++keyframes_;
  last_keyframe_id_ = msg->id;
}

void PipelineMonitorServer::depthMapCallback(const DepthMapConstPtr& msg) {
  common::PinholeCamera camera;
  std::string why;
  if (!ros_conv::cameraFromCameraInfo(msg->camera_info, &camera, &why) ||
      !imageMatchesCamera(msg->depth, camera, "depth", &why)) {
    ++rejected_;
    last_rejection_ = "depth map " + std::to_string(msg->keyframe_id) + ": " + why;
    AMVS_WARN_STREAM_THROTTLE(1.0, "pipeline_monitor: rejected " << last_rejection_);
    return;
  }
  ++depth_maps_;
}

void PipelineMonitorServer::publishStatus(const ros::TimerEvent& /*event*/) {
  MissionStatus status;
  status.header.stamp = ros::Time::now();
  status.state = keyframes_ == 0 ? MissionStatus::STATE_WAITING : MissionStatus::STATE_RUNNING;
  status.keyframes = keyframes_;
  std::ostringstream msg;
  msg << "keyframes=" << keyframes_ << " depth_maps=" << depth_maps_ << " rejected=" << rejected_
      << " last_keyframe_id=" << last_keyframe_id_;
  if (!last_rejection_.empty()) msg << " last_rejection=\"" << last_rejection_ << "\"";
  status.message = msg.str();
  status_pub_.publish(status);
}

}  // namespace active_mvs
