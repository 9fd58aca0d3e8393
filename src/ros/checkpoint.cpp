#include "active_mvs/ros/checkpoint.h"

#include <fstream>
#include <utility>

#include <unistd.h>

#include <ros/console.h>
#include <std_msgs/UInt32.h>

#include "active_mvs/ros/log_throttle.h"

namespace active_mvs {
namespace ros_checkpoint {

Checkpoint::Checkpoint(std::string node, std::string path, double interval_s, double warn_period_s)
    : node_(std::move(node)),
      path_(std::move(path)),
      interval_s_(interval_s),
      warn_period_s_(warn_period_s) {}

bool Checkpoint::restore(const FileFn& read, const std::string& empty) const {
  if (path_.empty()) return false;
  if (!std::ifstream(path_)) {
    ROS_INFO_STREAM(node_ << ": checkpoints every " << interval_s_ << " sim s to " << path_);
    return false;
  }
  std::string why;
  if (!read(path_, &why)) {
    // A broken checkpoint must not keep the node from running.
    ROS_ERROR_STREAM(node_ << ": not restored, starting with " << empty << ": " << why);
    return false;
  }
  return true;
}

void Checkpoint::maybeWrite(const ros::Time& stamp, const FileFn& write) {
  if (path_.empty()) return;
  if (!last_.isZero() && (stamp - last_).toSec() < interval_s_) return;
  std::string why;
  if (!write(path_, &why)) {
    AMVS_WARN_STREAM_THROTTLE(warn_period_s_, node_ << ": checkpoint failed: " << why);
    return;
  }
  last_ = stamp;
}

ros::Publisher announceStart(ros::NodeHandle& nh, const std::string& topic) {
  ros::Publisher pub = nh.advertise<std_msgs::UInt32>(topic, 1, true);
  std_msgs::UInt32 pid;
  pid.data = static_cast<std::uint32_t>(::getpid());
  pub.publish(pid);
  return pub;
}

}  // namespace ros_checkpoint
}  // namespace active_mvs
