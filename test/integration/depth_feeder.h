// Test helper of the depth_node rostests: publishes keyframes on slam/keyframe one at a
// time, waiting for each depth/ack (lockstep, as the simulator does), and collects the
// depth maps on depth/depth_map by keyframe id.
#pragma once

#include <cstdint>
#include <map>

#include <ros/ros.h>
#include <std_msgs/UInt32.h>

#include "active_mvs/DepthMap.h"
#include "active_mvs/Keyframe.h"

namespace active_mvs {
namespace test {

class DepthFeeder {
 public:
  explicit DepthFeeder(ros::NodeHandle& nh) {
    depth_sub_ = nh.subscribe<DepthMap>(
        "depth/depth_map", 50, [this](const DepthMapConstPtr& m) { maps_[m->keyframe_id] = m; });
    ack_sub_ =
        nh.subscribe<std_msgs::UInt32>("depth/ack", 100, [this](const std_msgs::UInt32ConstPtr& m) {
          last_ack_ = m->data;
          ++acks_;
        });
    pub_ = nh.advertise<Keyframe>("slam/keyframe", 10);
  }

  /// Waits (wall clock) until depth_node is connected both ways; false on timeout.
  bool waitForConnections(double timeout_s = 20.0) {
    const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(timeout_s);
    while (ros::ok() && ros::WallTime::now() < deadline) {
      if (pub_.getNumSubscribers() > 0 && ack_sub_.getNumPublishers() > 0 &&
          depth_sub_.getNumPublishers() > 0)
        return true;
      ros::WallDuration(0.05).sleep();
    }
    return false;
  }

  /// Publishes kf and waits for the next acknowledgement; false on timeout.
  bool sendAndWait(const Keyframe& kf, double timeout_s = 30.0) {
    const int before = acks_;
    pub_.publish(kf);
    const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(timeout_s);
    while (ros::ok() && acks_ == before && ros::WallTime::now() < deadline) {
      ros::spinOnce();
      ros::WallDuration(0.005).sleep();
    }
    return acks_ > before;
  }

  /// Spins until n depth maps have arrived or timeout_s passed.
  void waitForMaps(std::size_t n, double timeout_s = 10.0) {
    const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(timeout_s);
    while (ros::ok() && maps_.size() < n && ros::WallTime::now() < deadline) {
      ros::spinOnce();
      ros::WallDuration(0.02).sleep();
    }
  }

  std::uint32_t lastAck() const { return last_ack_; }
  const std::map<std::uint32_t, DepthMapConstPtr>& maps() const { return maps_; }

 private:
  ros::Subscriber depth_sub_, ack_sub_;
  ros::Publisher pub_;
  std::map<std::uint32_t, DepthMapConstPtr> maps_;
  std::uint32_t last_ack_ = 0;
  int acks_ = 0;
};

}  // namespace test
}  // namespace active_mvs
