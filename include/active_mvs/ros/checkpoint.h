/// \file
/// Respawned nodes (issue 15): a node's periodic checkpoint (the model nodes write their state
/// to a file every so many seconds of sim time and restore it when they start again; the node
/// says how to read and write, this says when and logs what happened), and the latched start
/// message by which the simulator's lockstep gate learns of a respawn.
#pragma once

#include <functional>
#include <string>

#include <ros/node_handle.h>
#include <ros/publisher.h>
#include <ros/time.h>

namespace active_mvs {
namespace ros_checkpoint {

/// Reads or writes the state at a path; false with the cause in *why.
using FileFn = std::function<bool(const std::string& path, std::string* why)>;

class Checkpoint {
 public:
  /// None (no path): restore and maybeWrite do nothing.
  Checkpoint() = default;
  /// node: the name in the log lines; path: the file (empty: no checkpoints); interval_s:
  /// sim seconds between two; warn_period_s: throttle of the failure warnings (wall s).
  Checkpoint(std::string node, std::string path, double interval_s, double warn_period_s);
  const std::string& path() const { return path_; }
  /// At start: when the file exists, read() restores the state from it, and a failure is
  /// logged as an error (the node then starts empty, as `empty` says: "an empty model").
  /// Without a file, logs where the checkpoints will go. True if the state was restored.
  bool restore(const FileFn& read, const std::string& empty) const;
  /// After an input stamped `stamp`: write() when interval_s of sim time has passed since
  /// the last checkpoint, or none was written yet; a failure is warned and tried again at
  /// the next input.
  void maybeWrite(const ros::Time& stamp, const FileFn& write);

 private:
  std::string node_, path_;
  double interval_s_ = 0.0, warn_period_s_ = 0.0;
  ros::Time last_;  ///< stamp of the input the last checkpoint held (0: none)
};

/// Advertises `topic` (std_msgs/UInt32, latched) and publishes this process's pid on it once:
/// a second message on it tells the simulator that the node was respawned. Keep the publisher.
ros::Publisher announceStart(ros::NodeHandle& nh, const std::string& topic);

}  // namespace ros_checkpoint
}  // namespace active_mvs
