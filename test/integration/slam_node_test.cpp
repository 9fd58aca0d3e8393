// rostest of slam_node (ground-truth mode): keyframes at the frame interval, their pose =
// odometry x camera mount, covisible predecessors listed; a frame with a non-finite pose
// is skipped.
#include <cmath>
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

namespace c = active_mvs::common;

TEST(SlamNode, GroundTruthKeyframesAtTheInterval) {
  ros::NodeHandle nh;
  std::vector<active_mvs::KeyframeConstPtr> keyframes;
  int poses = 0;
  ros::Subscriber kf_sub = nh.subscribe<active_mvs::Keyframe>(
      "slam/keyframe", 20, [&](const active_mvs::KeyframeConstPtr& m) { keyframes.push_back(m); });
  ros::Subscriber pose_sub = nh.subscribe<geometry_msgs::PoseStamped>(
      "slam/pose", 50, [&](const geometry_msgs::PoseStampedConstPtr&) { ++poses; });
  ros::Publisher image_pub = nh.advertise<sensor_msgs::Image>("stereo/left/image_raw", 50);
  ros::Publisher info_pub = nh.advertise<sensor_msgs::CameraInfo>("stereo/left/camera_info", 50);
  ros::Publisher odom_pub = nh.advertise<nav_msgs::Odometry>("ground_truth/odometry", 50);
  tf2_ros::StaticTransformBroadcaster static_tf;

  // Camera mount: optical frame in the body (x forward, z up), pitched 5 degrees down.
  const Eigen::Matrix3d R_B_C = c::R_body_optical(5.0 * M_PI / 180.0);
  c::Transform T_B_C = c::Transform::Identity();
  T_B_C.linear() = R_B_C;
  T_B_C.translation() = Eigen::Vector3d(0.1, 0.055, -0.05);
  geometry_msgs::TransformStamped mount;
  mount.header.stamp = ros::Time(0.01);
  mount.header.frame_id = "base_link";
  mount.child_frame_id = "camera_left_optical";
  const geometry_msgs::Pose mp = active_mvs::ros_conv::poseFromTransform(T_B_C);
  mount.transform.translation.x = mp.position.x;
  mount.transform.translation.y = mp.position.y;
  mount.transform.translation.z = mp.position.z;
  mount.transform.rotation = mp.orientation;
  static_tf.sendTransform(mount);

  const ros::WallTime connect_deadline = ros::WallTime::now() + ros::WallDuration(20.0);
  while (ros::ok() &&
         (image_pub.getNumSubscribers() == 0 || odom_pub.getNumSubscribers() == 0 ||
          info_pub.getNumSubscribers() == 0 || kf_sub.getNumPublishers() == 0) &&
         ros::WallTime::now() < connect_deadline) {
    ros::WallDuration(0.05).sleep();
  }
  ros::WallDuration(1.0).sleep();  // let the node's tf listener receive the static mount

  const c::PinholeCamera cam = c::PinholeCamera::fromHorizontalFov(64, 40, M_PI / 2);
  std::vector<c::Transform> T_W_B;
  for (int i = 0; i < 13; ++i) {
    const ros::Time stamp(1.0 + 0.1 * i);
    c::Transform T = c::Transform::Identity();
    T.translation() = Eigen::Vector3d(0.3 * i, 0.0, 2.0);
    T_W_B.push_back(T);
    nav_msgs::Odometry odom;
    odom.header.stamp = stamp;
    odom.header.frame_id = "world";
    odom.child_frame_id = "base_link";
    odom.pose.pose = active_mvs::ros_conv::poseFromTransform(T);
    if (i == 6) odom.pose.pose.position.y = std::nan("");  // a broken ground truth: skipped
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
    for (std::size_t k = 0; k < img.data.size(); ++k) img.data[k] = (k * 37 + i * 11) % 251;
    odom_pub.publish(odom);
    info_pub.publish(info);
    ros::WallDuration(0.02).sleep();
    image_pub.publish(img);
    ros::WallDuration(0.05).sleep();
  }
  const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(5.0);
  while (ros::ok() && keyframes.size() < 4 && ros::WallTime::now() < deadline) {
    ros::spinOnce();
    ros::WallDuration(0.02).sleep();
  }
  ros::WallDuration(0.3).sleep();
  ros::spinOnce();
  // 12 valid frames (frame 6 skipped), a keyframe every 3rd: frames 0, 3, 7, 10.
  ASSERT_EQ(keyframes.size(), 4u);
  EXPECT_EQ(poses, 12);
  const int frame_of[4] = {0, 3, 7, 10};
  for (std::size_t k = 0; k < keyframes.size(); ++k) {
    EXPECT_EQ(keyframes[k]->id, k);
    c::Transform T;
    std::string why;
    ASSERT_TRUE(active_mvs::ros_conv::transformFromPose(keyframes[k]->pose, &T, &why)) << why;
    const c::Transform expected = T_W_B[frame_of[k]] * T_B_C;
    EXPECT_LT((T.translation() - expected.translation()).norm(), 1e-6);
    EXPECT_LT(c::rotationAngle(T.linear(), expected.linear()), 1e-6);
    EXPECT_EQ(keyframes[k]->image.width, 64u);
    if (k > 0) {
      ASSERT_FALSE(keyframes[k]->covisible_ids.empty());
      EXPECT_EQ(keyframes[k]->covisible_ids.front(), k - 1);
      EXPECT_EQ(keyframes[k]->covisible_ids.size(), keyframes[k]->covisible_weights.size());
    }
  }
}

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "slam_node_test");
  ros::NodeHandle nh;
  ros::AsyncSpinner spinner(1);
  spinner.start();
  return RUN_ALL_TESTS();
}
