/// \file
/// PipelineMonitorServer: watches the reconstruction pipeline's topics, validates the
/// messages it sees against their contracts and reports counts on `monitor/status`.
#pragma once

#include <cstdint>
#include <string>

#include <ros/ros.h>

#include "active_mvs/DepthMap.h"
#include "active_mvs/Keyframe.h"

namespace active_mvs {

/// Owns the monitor's subscribers, publisher and timer. Single-threaded spinner.
///
/// Subscribes: `slam/keyframe` (Keyframe), `depth/depth_map` (DepthMap).
/// Publishes:  `monitor/status` (MissionStatus) at ~publish_rate_hz.
/// Parameters (private): `publish_rate_hz` (double, > 0, default 1.0).
class PipelineMonitorServer {
 public:
  struct Config {
    double publish_rate_hz = 1.0;
    bool isValid(std::string* why) const;
  };

  /// Loads the Config from nh_private; on an invalid value logs the field and throws
  /// std::invalid_argument (the node exits non-zero).
  PipelineMonitorServer(const ros::NodeHandle& nh, const ros::NodeHandle& nh_private);

 private:
  void keyframeCallback(const KeyframeConstPtr& msg);
  void depthMapCallback(const DepthMapConstPtr& msg);
  void publishStatus(const ros::TimerEvent& event);

  ros::NodeHandle nh_;
  ros::NodeHandle nh_private_;
  Config config_;
  ros::Subscriber keyframe_sub_;
  ros::Subscriber depth_sub_;
  ros::Publisher status_pub_;
  ros::Timer timer_;

  uint32_t keyframes_ = 0;
  uint32_t depth_maps_ = 0;
  uint32_t rejected_ = 0;
  int64_t last_keyframe_id_ = -1;
  std::string last_rejection_;
};

}  // namespace active_mvs
