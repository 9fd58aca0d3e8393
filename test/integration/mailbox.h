/// \file
/// For rostest nodes: messages received in an AsyncSpinner thread and read by the test
/// thread under one lock, and a waiting on them without sleeps; the static tf of a rig mount.
#pragma once

#include <chrono>
#include <condition_variable>
#include <mutex>
#include <string>

#include <geometry_msgs/TransformStamped.h>
#include <ros/ros.h>
#include <boost/shared_ptr.hpp>

#include "active_mvs/common/se3.h"
#include "active_mvs/ros/conversions.h"

namespace active_mvs_test {

/// Derive the test's record of what arrived from it; its fields are guarded by mutex.
struct Mailbox {
  std::mutex mutex;
  std::condition_variable changed;

  /// Waits (wall time) until done() holds, with the lock held while it is evaluated.
  template <typename F>
  bool waitFor(const F& done, double timeout_s) {
    std::unique_lock<std::mutex> lock(mutex);
    return changed.wait_for(lock, std::chrono::duration<double>(timeout_s), done);
  }

  /// A subscriber whose callback runs store(msg) under the lock, then wakes waitFor.
  template <typename M, typename F>
  ros::Subscriber subscribe(ros::NodeHandle& nh, const std::string& topic, uint32_t queue,
                            F store) {
    return nh.subscribe<M>(topic, queue, [this, store](const boost::shared_ptr<const M>& m) {
      std::lock_guard<std::mutex> lock(mutex);
      store(m);
      changed.notify_all();
    });
  }
};

/// The static transform parent -> child of T (child in parent), stamped just after zero.
inline geometry_msgs::TransformStamped transformMsg(const active_mvs::common::Transform& T,
                                                    const std::string& parent,
                                                    const std::string& child) {
  geometry_msgs::TransformStamped t;
  t.header.stamp = ros::Time(0.01);
  t.header.frame_id = parent;
  t.child_frame_id = child;
  const geometry_msgs::Pose p = active_mvs::ros_conv::poseFromTransform(T);
  t.transform.translation.x = p.position.x;
  t.transform.translation.y = p.position.y;
  t.transform.translation.z = p.position.z;
  t.transform.rotation = p.orientation;
  return t;
}

}  // namespace active_mvs_test
