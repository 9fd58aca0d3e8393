#include "active_mvs/ros/slam_server.h"

#include <cmath>
#include <stdexcept>

#include <geometry_msgs/PoseStamped.h>

#include "active_mvs/Keyframe.h"
#include "active_mvs/common/validation.h"
#include "active_mvs/ros/conversions.h"
#include "active_mvs/ros/log_throttle.h"
#include "active_mvs/ros/ros_params.h"

namespace active_mvs {

bool SlamServer::Config::isValid(std::string* why) const {
  if (mode != "ground_truth")
    return common::invalid(
        why,
        "mode must be \"ground_truth\" (the visual mode is not there yet), got \"" + mode + "\"");
  std::string sub;
  if (!keyframer.isValid(&sub)) return common::invalid(why, "keyframer: " + sub);
  if (world_frame.empty()) return common::invalid(why, "world_frame must not be empty");
  if (!(max_odometry_dt_s > 0.0)) return common::invalid(why, "max_odometry_dt_s must be > 0");
  if (max_queued_images < 1) return common::invalid(why, "max_queued_images must be >= 1");
  return true;
}

SlamServer::SlamServer(const ros::NodeHandle& nh, const ros::NodeHandle& nh_private)
    : nh_(nh), nh_private_(nh_private), tf_listener_(tf_buffer_) {
  Config& c = config_;
  try {
    ros_params::read(nh_private_, "mode", &c.mode);
    ros_params::read(nh_private_, "keyframe_interval", &c.keyframer.frame_interval);
    ros_params::read(nh_private_, "overlap_depth_m", &c.keyframer.overlap_depth_m);
    ros_params::read(nh_private_, "min_overlap", &c.keyframer.min_overlap);
    ros_params::read(nh_private_, "max_covisible", &c.keyframer.max_covisible);
    ros_params::read(nh_private_, "world_frame", &c.world_frame);
    ros_params::read(nh_private_, "max_odometry_dt_s", &c.max_odometry_dt_s);
    ros_params::read(nh_private_, "warn_period_s", &c.warn_period_s);
    ros_params::rejectUnknown(nh_private_);
  } catch (const std::invalid_argument& e) {
    ROS_FATAL_STREAM("slam_node: " << e.what());
    throw;
  }
  std::string why;
  if (!c.isValid(&why)) {
    ROS_FATAL_STREAM("slam_node: invalid parameter: " << why);
    throw std::invalid_argument(why);
  }
  ROS_INFO_STREAM("slam_node: mode " << c.mode << ", keyframe every " << c.keyframer.frame_interval
                                     << " frames, covisibility at " << c.keyframer.overlap_depth_m
                                     << " m with overlap >= " << c.keyframer.min_overlap
                                     << " (at most " << c.keyframer.max_covisible << ")");
  keyframer_ = std::make_unique<slam::GroundTruthKeyframer>(c.keyframer);
  pose_pub_ = nh_.advertise<geometry_msgs::PoseStamped>("slam/pose", 10);
  keyframe_pub_ = nh_.advertise<Keyframe>("slam/keyframe", 10);
  info_sub_ = nh_.subscribe("stereo/left/camera_info", 5, &SlamServer::cameraInfoCallback, this);
  odom_sub_ = nh_.subscribe("ground_truth/odometry", 200, &SlamServer::odometryCallback, this);
  image_sub_ = nh_.subscribe("stereo/left/image_raw", 20, &SlamServer::imageCallback, this);
  retry_timer_ = nh_.createWallTimer(ros::WallDuration(0.05), [this](const ros::WallTimerEvent&) {
    if (!queue_.empty()) processQueue();
  });
}

void SlamServer::cameraInfoCallback(const sensor_msgs::CameraInfoConstPtr& msg) {
  camera_info_ = msg;
  processQueue();
}

void SlamServer::odometryCallback(const nav_msgs::OdometryConstPtr& msg) {
  odometry_.push_back(msg);
  while (odometry_.size() > 400) odometry_.pop_front();
  processQueue();
}

void SlamServer::imageCallback(const sensor_msgs::ImageConstPtr& msg) {
  queue_.push_back(msg);
  while (static_cast<int>(queue_.size()) > config_.max_queued_images) {
    ++rejected_;
    AMVS_WARN_STREAM_THROTTLE(config_.warn_period_s,
                              "slam_node: dropped an image still waiting for its "
                              "ground-truth odometry, camera_info or camera mount transform ("
                                  << rejected_ << " so far)");
    queue_.pop_front();
  }
  processQueue();
}

void SlamServer::processQueue() {
  while (!queue_.empty() && processImage(queue_.front()) == 1) queue_.pop_front();
}

int SlamServer::processImage(const sensor_msgs::ImageConstPtr& msg) {
  auto reject = [&](const std::string& why) {
    ++rejected_;
    AMVS_WARN_STREAM_THROTTLE(
        config_.warn_period_s,
        "slam_node: skipped an image: " << why << " (" << rejected_ << " skipped so far)");
    return 1;
  };
  // The body pose at the image time: the odometry at that stamp, else interpolated
  // between the two around it (at most 0.05 s apart).
  const ros::Time stamp = msg->header.stamp;
  nav_msgs::OdometryConstPtr odom, before, after;
  double best = config_.max_odometry_dt_s;
  for (const auto& o : odometry_) {
    const double dt = std::abs((o->header.stamp - stamp).toSec());
    if (o->header.stamp <= stamp && (!before || o->header.stamp > before->header.stamp)) before = o;
    if (o->header.stamp >= stamp && (!after || o->header.stamp < after->header.stamp)) after = o;
    if (dt <= best) {
      best = dt;
      odom = o;
    }
  }
  std::string why;
  common::Transform T_W_B;
  if (odom) {
    if (!ros_conv::transformFromPose(odom->pose.pose, &T_W_B, &why)) return reject(why);
  } else if (before && after && (after->header.stamp - before->header.stamp).toSec() < 0.05) {
    common::Transform T0, T1;
    if (!ros_conv::transformFromPose(before->pose.pose, &T0, &why) ||
        !ros_conv::transformFromPose(after->pose.pose, &T1, &why))
      return reject(why);
    const double span = (after->header.stamp - before->header.stamp).toSec();
    T_W_B = common::interpolate(T0, T1,
                                span > 0.0 ? (stamp - before->header.stamp).toSec() / span : 0.0);
    odom = before;
  } else {
    return after ? reject("no ground-truth odometry at the image time") : 0;
  }
  if (!camera_info_) {
    AMVS_INFO_STREAM_THROTTLE(config_.warn_period_s, "slam_node: waiting for camera_info");
    return 0;
  }
  common::PinholeCamera camera;
  if (!ros_conv::cameraFromCameraInfo(*camera_info_, &camera, &why)) return reject(why);
  if (static_cast<int>(msg->width) != camera.width() ||
      static_cast<int>(msg->height) != camera.height())
    return reject("image size differs from camera_info");
  common::Transform T_B_C;
  try {
    const geometry_msgs::TransformStamped tf =
        tf_buffer_.lookupTransform(odom->child_frame_id, msg->header.frame_id, ros::Time(0));
    geometry_msgs::Pose p;
    p.position.x = tf.transform.translation.x;
    p.position.y = tf.transform.translation.y;
    p.position.z = tf.transform.translation.z;
    p.orientation = tf.transform.rotation;
    if (!ros_conv::transformFromPose(p, &T_B_C, &why)) return reject(why);
    mount_seen_ = true;
  } catch (const tf2::TransformException& e) {
    // Before the first mount transform arrives, wait; after it, a frame without one is bad input.
    if (mount_seen_) return reject(std::string("no camera mount transform: ") + e.what());
    AMVS_INFO_STREAM_THROTTLE(config_.warn_period_s,
                              "slam_node: waiting for the camera mount transform ("
                                  << odom->child_frame_id << " -> " << msg->header.frame_id
                                  << "): " << e.what());
    return 0;
  }
  const common::Transform T_W_C = T_W_B * T_B_C;
  geometry_msgs::PoseStamped pose;
  pose.header.stamp = stamp;
  pose.header.frame_id = config_.world_frame;
  pose.pose = ros_conv::poseFromTransform(T_W_C);
  pose_pub_.publish(pose);
  if (!last_frame_stamp_.isZero() && stamp <= last_frame_stamp_) return 1;  // sent again

  slam::GroundTruthKeyframer::Decision d;
  if (!keyframer_->addFrame(T_W_C, camera, &d, &why)) return reject(why);
  last_frame_stamp_ = stamp;
  if (!d.is_keyframe) return 1;
  Keyframe kf;
  kf.header.stamp = stamp;
  kf.header.frame_id = config_.world_frame;
  kf.id = d.id;
  kf.pose = pose.pose;
  kf.image = *msg;
  kf.camera_info = *camera_info_;
  kf.covisible_ids = d.covisible_ids;
  kf.covisible_weights = d.covisible_weights;
  keyframe_pub_.publish(kf);
  return 1;
}

}  // namespace active_mvs
