// rostest of slam_node (ground-truth mode): keyframes at the frame interval, their pose =
// odometry x camera mount, covisible predecessors listed; a frame with a non-finite pose
// is skipped. Waits on the node's output only (no sleeps): the callbacks run in an
// AsyncSpinner thread and hand over under a lock.
#include <algorithm>
#include <cmath>
#include <map>
#include <mutex>
#include <string>
#include <vector>

#include <geometry_msgs/PoseStamped.h>
#include <gtest/gtest.h>
#include <nav_msgs/Odometry.h>
#include <ros/ros.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/Image.h>
#include <tf2_ros/static_transform_broadcaster.h>

#include "active_mvs/Keyframe.h"
#include "active_mvs/common/se3.h"
#include "active_mvs/ros/conversions.h"
#include "mailbox.h"

namespace c = active_mvs::common;

namespace {

// What the spinner thread receives, read by the test thread under the lock.
struct Received : active_mvs_test::Mailbox {
  std::vector<active_mvs::KeyframeConstPtr> keyframes;
  std::vector<ros::Time> pose_stamps;  // in arrival order
};

}  // namespace

TEST(SlamNode, GroundTruthKeyframesAtTheInterval) {
  ros::NodeHandle nh;
  Received rx;
  ros::Subscriber kf_sub = rx.subscribe<active_mvs::Keyframe>(
      nh, "slam/keyframe", 50,
      [&](const active_mvs::KeyframeConstPtr& m) { rx.keyframes.push_back(m); });
  ros::Subscriber pose_sub = rx.subscribe<geometry_msgs::PoseStamped>(
      nh, "slam/pose", 100, [&](const geometry_msgs::PoseStampedConstPtr& m) {
        rx.pose_stamps.push_back(m->header.stamp);
      });
  ros::Publisher image_pub = nh.advertise<sensor_msgs::Image>("stereo/left/image_raw", 50);
  ros::Publisher info_pub = nh.advertise<sensor_msgs::CameraInfo>("stereo/left/camera_info", 50);
  ros::Publisher odom_pub = nh.advertise<nav_msgs::Odometry>("ground_truth/odometry", 50);
  tf2_ros::StaticTransformBroadcaster static_tf;

  // Camera mount: optical frame in the body (x forward, z up), pitched 5 degrees down.
  const Eigen::Matrix3d R_B_C = c::R_body_optical(5.0 * M_PI / 180.0);
  c::Transform T_B_C = c::Transform::Identity();
  T_B_C.linear() = R_B_C;
  T_B_C.translation() = Eigen::Vector3d(0.1, 0.055, -0.05);
  static_tf.sendTransform(active_mvs_test::transformMsg(T_B_C, "base_link", "camera_left_optical"));

  const ros::WallTime connect_deadline = ros::WallTime::now() + ros::WallDuration(20.0);
  while (ros::ok() &&
         (image_pub.getNumSubscribers() == 0 || odom_pub.getNumSubscribers() == 0 ||
          info_pub.getNumSubscribers() == 0 || kf_sub.getNumPublishers() == 0 ||
          pose_sub.getNumPublishers() == 0) &&
         ros::WallTime::now() < connect_deadline) {
    ros::WallDuration(0.05).sleep();
  }

  const c::PinholeCamera cam = c::PinholeCamera::fromHorizontalFov(64, 40, M_PI / 2);
  std::map<ros::Time, c::Transform> T_W_B;  // of every frame sent, by stamp
  auto sendFrame = [&](const ros::Time& stamp, const c::Transform& T, bool broken_odometry) {
    T_W_B[stamp] = T;
    nav_msgs::Odometry odom;
    odom.header.stamp = stamp;
    odom.header.frame_id = "world";
    odom.child_frame_id = "base_link";
    odom.pose.pose = active_mvs::ros_conv::poseFromTransform(T);
    if (broken_odometry) odom.pose.pose.position.y = std::nan("");
    std_msgs::Header h;
    h.stamp = stamp;
    h.frame_id = "camera_left_optical";
    sensor_msgs::CameraInfo info = active_mvs::ros_conv::cameraInfoFromCamera(cam, h);
    sensor_msgs::Image img;
    img.header = h;
    img.width = cam.width();
    img.height = cam.height();
    img.encoding = "mono8";
    img.step = img.width;
    img.data.resize(img.step * img.height);
    const int seed = static_cast<int>(stamp.toNSec() / 1000000);
    for (std::size_t k = 0; k < img.data.size(); ++k) img.data[k] = (k * 37 + seed * 11) % 251;
    odom_pub.publish(odom);
    info_pub.publish(info);
    image_pub.publish(img);
  };
  auto hasPose = [&](const ros::Time& stamp) {
    return std::find(rx.pose_stamps.begin(), rx.pose_stamps.end(), stamp) != rx.pose_stamps.end();
  };

  // Warm-up frames until one has a pose: then the node holds camera_info and the static
  // camera mount (it publishes a pose only after both). The node skips an image that comes
  // before them; a warm-up frame that it takes late is just one more frame below.
  c::Transform T_warm = c::Transform::Identity();
  T_warm.translation() = Eigen::Vector3d(-1.0, 0.0, 2.0);
  bool warm = false;
  for (int k = 0; k < 40 && !warm && ros::ok(); ++k) {
    const ros::Time stamp(0.5 + 0.01 * k);
    sendFrame(stamp, T_warm, false);
    warm = rx.waitFor([&] { return hasPose(stamp); }, 0.5);
  }
  ASSERT_TRUE(warm) << "slam_node never published a pose (camera_info or the mount missing)";

  // 13 frames; the odometry of frame 6 is broken: skipped. The next frame goes once the
  // node has answered this one (its publisher queues are short: a burst could lose poses).
  for (int i = 0; i < 13; ++i) {
    c::Transform T = c::Transform::Identity();
    T.translation() = Eigen::Vector3d(0.3 * i, 0.0, 2.0);
    const ros::Time stamp(1.0 + 0.1 * i);
    sendFrame(stamp, T, i == 6);
    if (i != 6) {
      ASSERT_TRUE(rx.waitFor([&] { return hasPose(stamp); }, 20.0)) << "no pose of frame " << i;
    }
  }
  std::vector<ros::Time> pose_stamps;
  {
    std::lock_guard<std::mutex> lock(rx.mutex);
    pose_stamps = rx.pose_stamps;
  }
  // A pose for every frame taken, in order: the warm-up ones, then 12 (frame 6 skipped).
  std::size_t warm_up = 0;
  while (warm_up < pose_stamps.size() && pose_stamps[warm_up] < ros::Time(1.0)) ++warm_up;
  ASSERT_GE(warm_up, 1u);
  std::string received;
  for (const ros::Time& t : pose_stamps) received += " " + std::to_string(t.toSec());
  ASSERT_EQ(pose_stamps.size(), warm_up + 12) << "poses at" << received;
  for (int i = 0, j = 0; i < 13; ++i) {
    if (i == 6) continue;
    EXPECT_EQ(pose_stamps[warm_up + j++], ros::Time(1.0 + 0.1 * i)) << "frame " << i;
  }
  // A keyframe every 3rd frame taken, the first one included.
  const std::size_t expected = (pose_stamps.size() + 2) / 3;
  ASSERT_TRUE(rx.waitFor([&] { return rx.keyframes.size() >= expected; }, 10.0));
  std::vector<active_mvs::KeyframeConstPtr> keyframes;
  {
    std::lock_guard<std::mutex> lock(rx.mutex);
    keyframes = rx.keyframes;
  }
  ASSERT_EQ(keyframes.size(), expected);
  for (std::size_t k = 0; k < keyframes.size(); ++k) {
    EXPECT_EQ(keyframes[k]->id, k);
    const ros::Time stamp = pose_stamps[3 * k];
    EXPECT_EQ(keyframes[k]->header.stamp, stamp);
    c::Transform T;
    std::string why;
    ASSERT_TRUE(active_mvs::ros_conv::transformFromPose(keyframes[k]->pose, &T, &why)) << why;
    const c::Transform expected_T = T_W_B.at(stamp) * T_B_C;
    EXPECT_LT((T.translation() - expected_T.translation()).norm(), 1e-6);
    EXPECT_LT(c::rotationAngle(T.linear(), expected_T.linear()), 1e-6);
    EXPECT_EQ(keyframes[k]->image.width, 64u);
    if (k > 0) {
      ASSERT_FALSE(keyframes[k]->covisible_ids.empty());
      EXPECT_EQ(keyframes[k]->covisible_ids.front(), k - 1);
      EXPECT_EQ(keyframes[k]->covisible_ids.size(), keyframes[k]->covisible_weights.size());
    }
  }

  // The simulator sends an image again when it has waited long for its pose: the node
  // publishes that pose again but does not count the image as another frame, so the frames
  // after it become keyframes as if it had come once.
  std::vector<ros::Time> taken = pose_stamps;
  const ros::Time last(1.0 + 0.1 * 12);
  sendFrame(last, T_W_B.at(last), false);
  ASSERT_TRUE(rx.waitFor([&] { return rx.pose_stamps.size() > taken.size(); }, 20.0))
      << "no pose for the image sent again";
  for (int i = 13; i < 16; ++i) {
    c::Transform T = c::Transform::Identity();
    T.translation() = Eigen::Vector3d(0.3 * i, 0.0, 2.0);
    const ros::Time stamp(1.0 + 0.1 * i);
    sendFrame(stamp, T, false);
    ASSERT_TRUE(rx.waitFor([&] { return hasPose(stamp); }, 20.0)) << "no pose of frame " << i;
    taken.push_back(stamp);
  }
  // Of three more frames, one is a keyframe (every 3rd); counting the repeated image would
  // make it another of the three.
  const std::size_t expected_after = (taken.size() + 2) / 3;
  ASSERT_TRUE(rx.waitFor([&] { return rx.keyframes.size() >= expected_after; }, 10.0));
  std::lock_guard<std::mutex> lock(rx.mutex);
  ASSERT_EQ(rx.keyframes.size(), expected_after);
  for (std::size_t k = 0; k < rx.keyframes.size(); ++k)
    EXPECT_EQ(rx.keyframes[k]->header.stamp, taken[3 * k]) << "keyframe " << k;
}

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "slam_node_test");
  ros::NodeHandle nh;
  ros::AsyncSpinner spinner(1);
  spinner.start();
  return RUN_ALL_TESTS();
}
