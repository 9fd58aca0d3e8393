/// \file
/// DepthServer: depth_node, the online MVS of PAPER.md section IV (REMODE + post-processing)
/// as a ROS node around depth::DepthEstimator.
///
/// Subscribes: `slam/keyframe` (Keyframe), `slam/keyframe_poses` (KeyframePoses),
///             `planner/view_targets` (ViewTargets).
/// Publishes:  `depth/depth_map` (DepthMap), `depth/cloud` (PointCloud2, world frame, for
///             viewing), `depth/ack` (std_msgs/UInt32: the id of each keyframe once its
///             arrival has been fully processed, rejected ones included, for the
///             simulator's lockstep mode: an ack releases that keyframe only);
///             ground-truth mode: `depth/skipped` (std_msgs/UInt32: the id of each keyframe
///             no depth map will come for, unmatched or invalid).
/// Services:   `depth/flush` (std_srvs/Trigger): processes and publishes the references still
///             waiting for later keyframes (the end of a mission: scripts/mission calls it
///             before it saves the model). The same happens on SIGINT / SIGTERM once
///             flushOnShutdownSignal() is set.
///
/// Mode `ground_truth` (`scripts/mission --depth ground_truth`): instead of REMODE, each
/// keyframe's depth map is the simulator's true depth (`ground_truth/depth`, 32FC1, the left
/// camera, matched by stamp), every in-range pixel converged with a small fixed variance
/// (depth::groundTruthDepth), so that planning is measured apart from MVS errors.
#pragma once

#include <cstddef>
#include <cstdint>
#include <deque>
#include <memory>
#include <string>

#include <ros/ros.h>
#include <sensor_msgs/Image.h>
#include <std_srvs/Trigger.h>

#include "active_mvs/Keyframe.h"
#include "active_mvs/KeyframePoses.h"
#include "active_mvs/ViewTargets.h"
#include "active_mvs/depth/depth_estimator.h"
#include "active_mvs/depth/ground_truth_depth.h"

namespace active_mvs {

/// The depth node. Single-threaded (all work happens in the keyframe callback).
class DepthServer {
 public:
  struct Config {
    depth::DepthEstimator::Config estimator;
    std::string mode = "remode";  ///< "remode" or "ground_truth"
    depth::GroundTruthDepthConfig ground_truth;
    /// Ground-truth mode: keyframes wait at most this many true depth maps for theirs.
    int ground_truth_buffer = 30;
    std::string world_frame = "world";
    int cloud_stride_px = 4;     ///< depth/cloud keeps every n-th pixel in x and y
    double warn_period_s = 5.0;  ///< throttle of the bad-input warnings
    bool isValid(std::string* why) const;
  };

  /// Loads and checks the parameters (logs the effective values); on an invalid value logs
  /// the field and throws std::invalid_argument.
  DepthServer(const ros::NodeHandle& nh, const ros::NodeHandle& nh_private);
  /// Processes the references still pending and publishes their depth maps; returns how
  /// many it published.
  std::size_t flush();
  /// On SIGINT or SIGTERM: flush(), then ros::requestShutdown(). Installs the process's
  /// signal handlers, so the node must be initialised with ros::init_options::NoSigintHandler.
  void flushOnShutdownSignal();

  const Config& config() const { return config_; }

 private:
  void keyframeCallback(const KeyframeConstPtr& msg);
  void posesCallback(const KeyframePosesConstPtr& msg);
  void viewTargetsCallback(const ViewTargetsConstPtr& msg);
  void publish(const depth::DepthResult& result);
  void trueDepthCallback(const sensor_msgs::ImageConstPtr& msg);
  bool flushService(std_srvs::Trigger::Request& req, std_srvs::Trigger::Response& res);
  /// Polls the shutdown signal flag (set by the signal handler, which may do nothing else).
  void shutdownTimer(const ros::WallTimerEvent& event);
  /// Ground-truth mode: publishes every waiting keyframe whose true depth has arrived.
  void matchTrueDepth();
  /// Ground-truth mode: says on depth/skipped that no depth map will come for keyframe_id
  /// (volumetric_node, the last to finish a keyframe there, acknowledges it for the gate).
  void publishSkipped(std::uint32_t keyframe_id);

  ros::NodeHandle nh_, nh_private_;
  Config config_;
  std::unique_ptr<depth::DepthEstimator> estimator_;
  ros::Subscriber keyframe_sub_, poses_sub_, targets_sub_, true_depth_sub_;
  ros::ServiceServer flush_srv_;
  ros::WallTimer shutdown_timer_;
  bool ground_truth_mode_ = false;
  std::deque<sensor_msgs::ImageConstPtr> true_depths_;
  std::deque<KeyframeConstPtr> waiting_keyframes_;
  std::uint64_t unmatched_keyframes_ = 0;
  ros::Publisher depth_pub_, cloud_pub_, ack_pub_, skipped_pub_;
  /// Latched once at start (the pid): the lockstep gate learns of a respawn (issue 15).
  ros::Publisher started_pub_;
  std::uint64_t bad_keyframes_ = 0;
  std::uint64_t bad_pose_updates_ = 0;
  std::uint64_t bad_targets_ = 0;
  std::uint64_t published_ = 0;
};

}  // namespace active_mvs
