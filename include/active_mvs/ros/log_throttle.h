/// \file
/// Throttled log lines on wall time. ROS_*_THROTTLE counts ros::Time, the simulated clock in
/// a mission: while lockstep pauses the clock (a node waiting on a slow one), a throttled
/// warning said once is not said again until the clock moves, which is exactly when someone
/// needs to read it. These macros count wall seconds instead:
///   AMVS_WARN_STREAM_THROTTLE(config_.warn_period_s, "depth_node: skipped " << id);
#pragma once

#include <mutex>

#include <ros/console.h>
#include <ros/time.h>

namespace active_mvs {
namespace ros_log {

/// Lets a line through when at least period_s seconds have passed since the last one it let
/// through (the first always passes; period_s <= 0 lets every line through). Thread safe.
class WallThrottle {
 public:
  bool allow(double period_s, double now_s) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (has_last_ && now_s < last_s_ + period_s) return false;
    has_last_ = true;
    last_s_ = now_s;
    return true;
  }

 private:
  std::mutex mutex_;
  bool has_last_ = false;
  double last_s_ = 0.0;
};

}  // namespace ros_log
}  // namespace active_mvs

/// One throttle per call site (a function-local static), as ROS_*_THROTTLE has.
#define AMVS_LOG_STREAM_THROTTLE_WALL(log_macro, period_s, args)                 \
  do {                                                                           \
    static ::active_mvs::ros_log::WallThrottle amvs_wall_throttle_;              \
    if (amvs_wall_throttle_.allow((period_s), ::ros::WallTime::now().toSec())) { \
      log_macro(args);                                                           \
    }                                                                            \
  } while (false)
#define AMVS_WARN_STREAM_THROTTLE(period_s, args) \
  AMVS_LOG_STREAM_THROTTLE_WALL(ROS_WARN_STREAM, period_s, args)
#define AMVS_INFO_STREAM_THROTTLE(period_s, args) \
  AMVS_LOG_STREAM_THROTTLE_WALL(ROS_INFO_STREAM, period_s, args)
