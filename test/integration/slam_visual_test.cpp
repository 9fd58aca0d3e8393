// rostest of slam_node in visual mode: stereo pairs of the small scene rendered by the
// simulator core along an arc, published as the simulator does (odometry, left and right
// camera_info and images, the camera mount tf), one pair at a time waiting for its pose (as
// in lockstep). Checks the pose error, the keyframes, slam/keyframe_poses after the local
// BA, slam/track_state, and that bad input (a pair of the wrong size, a right image without
// its left one, a pair older than the last) is skipped without a pose and without the node
// dying.
#include <algorithm>
#include <cmath>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include <geometry_msgs/PoseStamped.h>
#include <gtest/gtest.h>
#include <nav_msgs/Odometry.h>
#include <ros/ros.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/Image.h>
#include <std_msgs/String.h>
#include <tf2_ros/static_transform_broadcaster.h>

#include "active_mvs/Keyframe.h"
#include "active_mvs/KeyframePoses.h"
#include "active_mvs/common/se3.h"
#include "active_mvs/ros/conversions.h"
#include "active_mvs/sim/renderer.h"
#include "active_mvs/sim/scene.h"
#include "mailbox.h"

namespace c = active_mvs::common;
namespace sim = active_mvs::sim;

namespace {

struct Received : active_mvs_test::Mailbox {
  std::vector<active_mvs::KeyframeConstPtr> keyframes;
  std::vector<active_mvs::KeyframePosesConstPtr> keyframe_poses;
  std::map<ros::Time, geometry_msgs::Pose> poses;
  std::vector<std::string> states;
};

sensor_msgs::Image imageMsg(const cv::Mat& m, const std_msgs::Header& h) {
  sensor_msgs::Image img;
  img.header = h;
  img.width = m.cols;
  img.height = m.rows;
  img.encoding = "mono8";
  img.step = m.cols;
  img.data.resize(img.step * img.height);
  for (int y = 0; y < m.rows; ++y)
    std::copy_n(m.ptr<unsigned char>(y), m.cols, &img.data[y * m.cols]);
  return img;
}

}  // namespace

TEST(SlamNodeVisual, TracksRenderedPairsAndSkipsBadInput) {
  sim::Scene scene;
  std::string why;
  ASSERT_TRUE(sim::loadScene(std::string(AMVS_SCENES_DIR) + "/small.yaml", &scene, &why)) << why;
  const auto cam = c::PinholeCamera::fromHorizontalFov(752, 480, M_PI / 2.0);
  const auto rig = sim::StereoRigConfig::forwardStereo(cam, 0.11, 5.0 * M_PI / 180.0);
  auto stereo = sim::StereoRenderer::create(rig, scene, sim::Renderer::Config(), &why);
  ASSERT_TRUE(stereo) << why;

  ros::NodeHandle nh;
  Received rx;
  ros::Subscriber kf_sub = rx.subscribe<active_mvs::Keyframe>(
      nh, "slam/keyframe", 50,
      [&](const active_mvs::KeyframeConstPtr& m) { rx.keyframes.push_back(m); });
  ros::Subscriber kfp_sub = rx.subscribe<active_mvs::KeyframePoses>(
      nh, "slam/keyframe_poses", 50,
      [&](const active_mvs::KeyframePosesConstPtr& m) { rx.keyframe_poses.push_back(m); });
  ros::Subscriber pose_sub = rx.subscribe<geometry_msgs::PoseStamped>(
      nh, "slam/pose", 100,
      [&](const geometry_msgs::PoseStampedConstPtr& m) { rx.poses[m->header.stamp] = m->pose; });
  ros::Subscriber state_sub = rx.subscribe<std_msgs::String>(
      nh, "slam/track_state", 100,
      [&](const std_msgs::StringConstPtr& m) { rx.states.push_back(m->data); });
  ros::Publisher left_pub = nh.advertise<sensor_msgs::Image>("stereo/left/image_raw", 50);
  ros::Publisher right_pub = nh.advertise<sensor_msgs::Image>("stereo/right/image_raw", 50);
  ros::Publisher left_info_pub =
      nh.advertise<sensor_msgs::CameraInfo>("stereo/left/camera_info", 50);
  ros::Publisher right_info_pub =
      nh.advertise<sensor_msgs::CameraInfo>("stereo/right/camera_info", 50);
  ros::Publisher odom_pub = nh.advertise<nav_msgs::Odometry>("ground_truth/odometry", 50);
  tf2_ros::StaticTransformBroadcaster static_tf;
  static_tf.sendTransform(
      {active_mvs_test::transformMsg(rig.T_B_CL, "base_link", "camera_left_optical"),
       active_mvs_test::transformMsg(rig.T_B_CR, "base_link", "camera_right_optical")});
  const ros::WallTime connect_deadline = ros::WallTime::now() + ros::WallDuration(20.0);
  while (ros::ok() &&
         (left_pub.getNumSubscribers() == 0 || right_pub.getNumSubscribers() == 0 ||
          odom_pub.getNumSubscribers() == 0 || right_info_pub.getNumSubscribers() == 0 ||
          pose_sub.getNumPublishers() == 0 || kfp_sub.getNumPublishers() == 0 ||
          state_sub.getNumPublishers() == 0 || kf_sub.getNumPublishers() == 0) &&
         ros::WallTime::now() < connect_deadline) {
    ros::WallDuration(0.05).sleep();
  }
  // The subscriber side sees a publisher before the publisher side has the connection: a
  // moment for the node's publishers to finish connecting (else its first message is lost).
  ros::WallDuration(1.0).sleep();

  const Eigen::Vector3d centre = scene.target_box_W.center();
  auto bodyPose = [&](int k) {
    const double r = 7.0, a = -M_PI / 2 + 0.05 * k / r;
    c::Transform T = c::Transform::Identity();
    T.translation() =
        Eigen::Vector3d(centre.x() + r * std::cos(a), centre.y() + r * std::sin(a), 2.0);
    T.linear() = Eigen::AngleAxisd(a + M_PI, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    return T;
  };
  auto publishPair = [&](const ros::Time& stamp, const cv::Mat& left, const cv::Mat& right,
                         const c::Transform& T_W_B, bool send_left = true) {
    nav_msgs::Odometry odom;
    odom.header.stamp = stamp;
    odom.header.frame_id = "world";
    odom.child_frame_id = "base_link";
    odom.pose.pose = active_mvs::ros_conv::poseFromTransform(T_W_B);
    std_msgs::Header hl, hr;
    hl.stamp = hr.stamp = stamp;
    hl.frame_id = "camera_left_optical";
    hr.frame_id = "camera_right_optical";
    sensor_msgs::CameraInfo li = active_mvs::ros_conv::cameraInfoFromCamera(cam, hl);
    sensor_msgs::CameraInfo ri = active_mvs::ros_conv::cameraInfoFromCamera(cam, hr);
    ri.P[3] = -cam.fx() * rig.baseline();
    odom_pub.publish(odom);
    left_info_pub.publish(li);
    right_info_pub.publish(ri);
    right_pub.publish(imageMsg(right, hr));
    if (send_left) left_pub.publish(imageMsg(left, hl));
  };

  const int frames = 40;
  double worst_m = 0.0;
  int missing = 0;
  for (int k = 0; k < frames; ++k) {
    const ros::Time stamp(1.0 + 0.1 * k);
    const sim::StereoFrame f = stereo->render(bodyPose(k), false);
    if (k == 15) {  // a pair of the wrong size, just before this one
      const cv::Mat small(120, 188, CV_8UC1, cv::Scalar(50));
      publishPair(stamp - ros::Duration(0.05), small, small, bodyPose(k));
    }
    if (k == 20)  // a right image without its left one
      publishPair(stamp - ros::Duration(0.05), f.left, f.right, bodyPose(k), false);
    publishPair(stamp, f.left, f.right, bodyPose(k));
    const bool got = rx.waitFor([&] { return rx.poses.count(stamp) > 0; }, 20.0);
    if (!got) {
      ++missing;
      continue;
    }
    c::Transform T;
    {
      std::lock_guard<std::mutex> lock(rx.mutex);
      ASSERT_TRUE(active_mvs::ros_conv::transformFromPose(rx.poses[stamp], &T, &why)) << why;
    }
    worst_m = std::max(worst_m, (T.translation() - f.T_W_CL.translation()).norm());
    if (k == 25) {  // the previous pair again, older than the last: skipped
      const sim::StereoFrame g = stereo->render(bodyPose(k - 1), false);
      publishPair(stamp - ros::Duration(0.1), g.left, g.right, bodyPose(k - 1));
    }
  }
  EXPECT_EQ(missing, 0);
  EXPECT_LT(worst_m, 0.1) << "largest position error over 2 m";
  // Keyframes at the interval (3 in the launch file), the first at the first frame.
  ASSERT_TRUE(rx.waitFor([&] { return !rx.keyframe_poses.empty(); }, 20.0))
      << "no slam/keyframe_poses after the local BA";
  // Topics are not ordered among themselves: the last state may come after the last pose.
  rx.waitFor([&] { return rx.states.size() >= static_cast<std::size_t>(frames); }, 5.0);
  std::lock_guard<std::mutex> lock(rx.mutex);
  ASSERT_GE(rx.keyframes.size(), static_cast<std::size_t>(frames / 3 - 1));
  EXPECT_EQ(rx.keyframes.front()->id, 0u);
  EXPECT_EQ(rx.keyframes.front()->header.stamp, ros::Time(1.0));
  for (std::size_t i = 1; i < rx.keyframes.size(); ++i) {
    EXPECT_EQ(rx.keyframes[i]->id, i);
    EXPECT_FALSE(rx.keyframes[i]->covisible_ids.empty());
  }
  EXPECT_FALSE(rx.keyframe_poses.front()->loop_closure);
  EXPECT_FALSE(rx.keyframe_poses.front()->ids.empty());
  // No pose for the skipped input: the wrong-size pair, the unpaired image, the old pair.
  EXPECT_EQ(rx.poses.count(ros::Time(1.0 + 0.1 * 15) - ros::Duration(0.05)), 0u);
  EXPECT_EQ(rx.poses.count(ros::Time(1.0 + 0.1 * 20) - ros::Duration(0.05)), 0u);
  EXPECT_EQ(rx.poses.size(), static_cast<std::size_t>(frames));
  EXPECT_EQ(rx.states.size(), static_cast<std::size_t>(frames));
  EXPECT_EQ(std::count(rx.states.begin(), rx.states.end(), "tracking"), frames);
}

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "slam_visual_test");
  ros::AsyncSpinner spinner(1);
  spinner.start();
  return RUN_ALL_TESTS();
}
