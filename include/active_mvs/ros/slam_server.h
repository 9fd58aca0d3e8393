/// \file
/// SlamServer: slam_node. Three modes (config/slam.yaml `mode`, slam::SlamMode):
///   - ground_truth (issue 4): camera poses from the simulator's ground truth
///     (ground_truth/odometry of the body and the tf of the camera mount), a keyframe at a
///     regular frame interval with covisible keyframes by view overlap
///     (slam::GroundTruthKeyframer);
///   - noisy_ground_truth (issue 14): the same with drift and noise on the poses
///     (slam::NoisyPoseModel), for controlled experiments;
///   - visual (issue 14): stereo visual SLAM on the left and right images
///     (slam::StereoSlam; local BA and loop closure on its own thread). The map starts at the
///     true pose of the first camera frame (the one use of the ground truth: it puts the map
///     in the simulator's world frame); after that only the images count.
/// The depth node does not care which mode made the keyframes.
///
/// Subscribes: `stereo/left/image_raw`, `stereo/left/camera_info`, `ground_truth/odometry`,
///             tf; in visual mode also `stereo/right/image_raw`, `stereo/right/camera_info`.
/// Publishes:  `slam/pose` (PoseStamped, T_world_camera), `slam/keyframe` (Keyframe); in
///             visual mode also `slam/keyframe_poses` (KeyframePoses, after every local BA
///             and loop closure), `slam/track_state` (std_msgs/String, one per frame:
///             tracking | lost | not_initialised; while lost slam/pose repeats the last
///             tracked pose and this says so) and `~map_points` (PointCloud2, for rviz).
#pragma once

#include <cstdint>
#include <deque>
#include <memory>
#include <string>
#include <vector>

#include <geometry_msgs/Pose.h>
#include <nav_msgs/Odometry.h>
#include <ros/ros.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/Image.h>
#include <tf2_ros/buffer.h>
#include <tf2_ros/transform_listener.h>

#include "active_mvs/common/se3.h"
#include "active_mvs/slam/ground_truth_keyframer.h"
#include "active_mvs/slam/noisy_pose_model.h"
#include "active_mvs/slam/slam_mode.h"
#include "active_mvs/slam/stereo_slam.h"

namespace active_mvs {

/// The SLAM node. Callbacks on one thread (ros::spin); the visual mode's back end runs on
/// StereoSlam's own thread.
class SlamServer {
 public:
  struct Config {
    std::string mode = "ground_truth";  ///< ground_truth | noisy_ground_truth | visual
    slam::GroundTruthKeyframer::Config keyframer;
    slam::NoisyPoseModel::Config noise;  ///< noisy_ground_truth mode
    slam::StereoSlam::Config visual;     ///< visual mode
    std::string world_frame = "world";
    double max_odometry_dt_s = 0.006;  ///< an image takes the odometry this close in time
    int max_queued_images = 20;        ///< images waiting for their odometry (or their pair)
    double max_stereo_dt_s = 0.001;    ///< visual: left and right stamps this close are a pair
    double map_points_period_s = 1.0;  ///< visual: ~map_points every this many wall s (0: off)
    double warn_period_s = 5.0;
    bool isValid(std::string* why) const;
  };

  /// Loads and checks the parameters; on an invalid value logs it and throws
  /// std::invalid_argument.
  SlamServer(const ros::NodeHandle& nh, const ros::NodeHandle& nh_private);

 private:
  void readParameters();
  void imageCallback(const sensor_msgs::ImageConstPtr& msg);
  void rightImageCallback(const sensor_msgs::ImageConstPtr& msg);
  void cameraInfoCallback(const sensor_msgs::CameraInfoConstPtr& msg);
  void rightCameraInfoCallback(const sensor_msgs::CameraInfoConstPtr& msg);
  void odometryCallback(const nav_msgs::OdometryConstPtr& msg);
  /// Handles queued images whose odometry, camera_info and mount transform have arrived.
  void processQueue();
  /// The queued images in the mode's way: processStereoQueue (visual) or processQueue.
  void processPending();
  /// Returns 1 (done or rejected) or 0 (odometry, camera_info or the camera mount transform
  /// not there yet: keep it queued). At start-up the first images can come before the first
  /// odometry, camera_info or static transform; in lockstep the simulator waits for their
  /// poses, so dropping them would stop the mission.
  int processImage(const sensor_msgs::ImageConstPtr& msg);
  /// The body pose at `stamp` from the odometry: 1 found (*odom the message whose child
  /// frame is the body), 0 not yet, -1 never (reason in *why).
  int bodyPoseAt(const ros::Time& stamp, common::Transform* T_W_B, nav_msgs::OdometryConstPtr* odom,
                 std::string* why);
  /// slam/keyframe for an image (stamped with it, camera_info_ as it is) at the camera pose.
  void publishKeyframe(const sensor_msgs::Image& image, std::uint32_t id,
                       const geometry_msgs::Pose& pose,
                       const std::vector<std::uint32_t>& covisible_ids,
                       const std::vector<std::uint32_t>& covisible_weights);
  /// The camera mount T_B_C (body_frame -> camera_frame) from tf: 1 found, 0 not yet (before
  /// the first one arrived: wait), -1 bad or missing after one was seen (reason in *why).
  int mountTransform(const std::string& body_frame, const std::string& camera_frame,
                     common::Transform* T_B_C, std::string* why);
  /// Visual mode: pairs the queued left and right images by stamp and tracks them.
  void processStereoQueue();
  /// Visual mode, one pair: 1 done or rejected, 0 wait (camera_info, the first pose).
  int processStereoPair(const sensor_msgs::ImageConstPtr& left,
                        const sensor_msgs::ImageConstPtr& right);
  /// Visual mode: keyframe pose updates and map points from the back end.
  void publishBackendOutput();
  int reject(const std::string& why);

  ros::NodeHandle nh_, nh_private_;
  Config config_;
  slam::SlamMode mode_ = slam::SlamMode::kGroundTruth;
  std::unique_ptr<slam::GroundTruthKeyframer> keyframer_;
  std::unique_ptr<slam::NoisyPoseModel> noise_;
  std::unique_ptr<slam::StereoSlam> visual_;
  tf2_ros::Buffer tf_buffer_;
  tf2_ros::TransformListener tf_listener_;
  ros::Subscriber image_sub_, info_sub_, odom_sub_, right_sub_, right_info_sub_;
  ros::WallTimer retry_timer_;  ///< retries the queue (the static transform has no callback)
  ros::WallTimer backend_timer_;
  ros::Publisher pose_pub_, keyframe_pub_, keyframe_poses_pub_, track_state_pub_, map_points_pub_;
  sensor_msgs::CameraInfoConstPtr camera_info_, right_camera_info_;
  std::deque<nav_msgs::OdometryConstPtr> odometry_;
  std::deque<sensor_msgs::ImageConstPtr> queue_, right_queue_;
  std::uint64_t rejected_ = 0;
  /// The stamp of the newest image given to the keyframer: an image no newer (the simulator
  /// sends the last one again when it has waited long for its pose) gets its pose published
  /// again but is not counted as another frame.
  ros::Time last_frame_stamp_;
  bool mount_seen_ = false;  ///< a camera mount transform was found once
  common::Transform last_noisy_T_W_C_ = common::Transform::Identity();
  geometry_msgs::Pose last_pose_;  ///< visual: the last published pose (resent, or while lost)
  bool have_pose_ = false;
  ros::WallTime last_map_points_;
};

}  // namespace active_mvs
