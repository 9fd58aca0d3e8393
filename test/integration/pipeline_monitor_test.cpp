// rostest: publishes Keyframe messages (one valid, one malformed) to the pipeline monitor
// and checks the MissionStatus it reports.
#include <gtest/gtest.h>
#include <ros/ros.h>

#include "active_mvs/Keyframe.h"
#include "active_mvs/MissionStatus.h"
#include "active_mvs/ros/conversions.h"

namespace {

active_mvs::Keyframe makeKeyframe(uint32_t id, int width, int height) {
  const active_mvs::common::PinholeCamera cam =
      active_mvs::common::PinholeCamera::fromHorizontalFov(width, height, M_PI / 2.0);
  active_mvs::Keyframe kf;
  kf.header.stamp = ros::Time::now();
  kf.header.frame_id = "camera_left_optical";
  kf.id = id;
  kf.pose.orientation.w = 1.0;
  kf.camera_info = active_mvs::ros_conv::cameraInfoFromCamera(cam, kf.header);
  kf.image.width = width;
  kf.image.height = height;
  kf.image.encoding = "mono8";
  kf.image.step = width;
  kf.image.data.assign(static_cast<size_t>(width) * height, 128);
  kf.covisible_ids = {id - 1};
  kf.covisible_weights = {42};
  return kf;
}

}  // namespace

TEST(PipelineMonitor, CountsValidKeyframesAndRejectsMalformed) {
  ros::NodeHandle nh;
  active_mvs::MissionStatusConstPtr last;
  ros::Subscriber sub = nh.subscribe<active_mvs::MissionStatus>(
      "monitor/status", 10, [&last](const active_mvs::MissionStatusConstPtr& m) { last = m; });
  ros::Publisher pub = nh.advertise<active_mvs::Keyframe>("slam/keyframe", 10);

  const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(20.0);
  while (pub.getNumSubscribers() == 0 && ros::WallTime::now() < deadline) {
    ros::WallDuration(0.05).sleep();
  }
  ASSERT_GT(pub.getNumSubscribers(), 0u) << "pipeline_monitor never subscribed to slam/keyframe";

  pub.publish(makeKeyframe(7, 64, 48));
  active_mvs::Keyframe bad = makeKeyframe(8, 64, 48);
  bad.image.width = 32;  // image no longer matches camera_info
  pub.publish(bad);

  while (ros::WallTime::now() < deadline) {
    ros::spinOnce();
    if (last && last->keyframes >= 1 &&
        last->message.find("rejected=1") != std::string::npos) {
      break;
    }
    ros::WallDuration(0.05).sleep();
  }
  ASSERT_TRUE(last) << "no status received on monitor/status";
  EXPECT_EQ(last->state, active_mvs::MissionStatus::STATE_RUNNING);
  EXPECT_EQ(last->keyframes, 1u);
  EXPECT_NE(last->message.find("last_keyframe_id=7"), std::string::npos) << last->message;
  EXPECT_NE(last->message.find("rejected=1"), std::string::npos) << last->message;
  EXPECT_NE(last->message.find("keyframe 8"), std::string::npos) << last->message;
}

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "pipeline_monitor_test");
  ros::NodeHandle nh;
  return RUN_ALL_TESTS();
}
