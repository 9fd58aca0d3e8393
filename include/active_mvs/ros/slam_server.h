/// \file
/// SlamServer: slam_node. So far its ground-truth mode (issue 4): camera poses from the
/// simulator's ground truth (ground_truth/odometry of the body and the tf of the camera
/// mount), a keyframe at a regular frame interval with covisible keyframes by view overlap
/// (slam::GroundTruthKeyframer). The visual SLAM mode comes later; the depth node does not
/// care which mode made the keyframes.
///
/// Subscribes: `stereo/left/image_raw`, `stereo/left/camera_info`, `ground_truth/odometry`, tf.
/// Publishes:  `slam/pose` (PoseStamped, T_world_camera), `slam/keyframe` (Keyframe).
#pragma once

#include <cstdint>
#include <deque>
#include <memory>
#include <string>

#include <nav_msgs/Odometry.h>
#include <ros/ros.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/Image.h>
#include <tf2_ros/buffer.h>
#include <tf2_ros/transform_listener.h>

#include "active_mvs/common/se3.h"
#include "active_mvs/slam/ground_truth_keyframer.h"

namespace active_mvs {

/// The SLAM node (ground-truth mode). Single-threaded.
class SlamServer {
 public:
  struct Config {
    std::string mode = "ground_truth";  ///< only "ground_truth" so far
    slam::GroundTruthKeyframer::Config keyframer;
    std::string world_frame = "world";
    double max_odometry_dt_s = 0.006;  ///< an image takes the odometry this close in time
    int max_queued_images = 20;        ///< images waiting for their odometry
    double warn_period_s = 5.0;
    bool isValid(std::string* why) const;
  };

  /// Loads and checks the parameters; on an invalid value logs it and throws
  /// std::invalid_argument.
  SlamServer(const ros::NodeHandle& nh, const ros::NodeHandle& nh_private);

 private:
  void imageCallback(const sensor_msgs::ImageConstPtr& msg);
  void cameraInfoCallback(const sensor_msgs::CameraInfoConstPtr& msg);
  void odometryCallback(const nav_msgs::OdometryConstPtr& msg);
  /// Handles queued images whose odometry, camera_info and mount transform have arrived.
  void processQueue();
  /// Returns 1 (done or rejected) or 0 (odometry, camera_info or the camera mount transform
  /// not there yet: keep it queued). At start-up the first images can come before the first
  /// odometry, camera_info or static transform; in lockstep the simulator waits for their
  /// poses, so dropping them would stop the mission.
  int processImage(const sensor_msgs::ImageConstPtr& msg);

  ros::NodeHandle nh_, nh_private_;
  Config config_;
  std::unique_ptr<slam::GroundTruthKeyframer> keyframer_;
  tf2_ros::Buffer tf_buffer_;
  tf2_ros::TransformListener tf_listener_;
  ros::Subscriber image_sub_, info_sub_, odom_sub_;
  ros::WallTimer retry_timer_;  ///< retries the queue (the static transform has no callback)
  ros::Publisher pose_pub_, keyframe_pub_;
  sensor_msgs::CameraInfoConstPtr camera_info_;
  std::deque<nav_msgs::OdometryConstPtr> odometry_;
  std::deque<sensor_msgs::ImageConstPtr> queue_;
  std::uint64_t rejected_ = 0;
  /// The stamp of the newest image given to the keyframer: an image no newer (the simulator
  /// sends the last one again when it has waited long for its pose) gets its pose published
  /// again but is not counted as another frame.
  ros::Time last_frame_stamp_;
  bool mount_seen_ = false;  ///< a camera mount transform was found once
};

}  // namespace active_mvs
