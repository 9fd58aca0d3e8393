#include <cmath>

#include <gtest/gtest.h>

#include "active_mvs/ros/conversions.h"

namespace c = active_mvs::common;
namespace rc = active_mvs::ros_conv;

TEST(Conversions, CameraInfoRoundTrip) {
  const c::PinholeCamera cam = c::PinholeCamera::fromHorizontalFov(752, 480, M_PI / 2.0);
  std_msgs::Header h;
  h.frame_id = "camera_left_optical";
  const sensor_msgs::CameraInfo info = rc::cameraInfoFromCamera(cam, h);
  EXPECT_EQ(info.header.frame_id, "camera_left_optical");
  c::PinholeCamera back;
  std::string why;
  ASSERT_TRUE(rc::cameraFromCameraInfo(info, &back, &why)) << why;
  EXPECT_EQ(back.width(), 752);
  EXPECT_EQ(back.height(), 480);
  EXPECT_DOUBLE_EQ(back.fx(), cam.fx());
  EXPECT_DOUBLE_EQ(back.cy(), cam.cy());
  // P matches K for an unrectified monocular camera.
  EXPECT_DOUBLE_EQ(info.P[0], info.K[0]);
  EXPECT_DOUBLE_EQ(info.P[6], info.K[5]);
}

TEST(Conversions, CameraInfoRejectsBadFields) {
  const c::PinholeCamera cam(100, 80, 50, 50, 49.5, 39.5);
  const sensor_msgs::CameraInfo good = rc::cameraInfoFromCamera(cam, std_msgs::Header());
  c::PinholeCamera out;
  std::string why;

  sensor_msgs::CameraInfo bad = good;
  bad.width = 0;
  EXPECT_FALSE(rc::cameraFromCameraInfo(bad, &out, &why));
  EXPECT_NE(why.find("zero size"), std::string::npos);

  bad = good;
  bad.K[0] = NAN;
  EXPECT_FALSE(rc::cameraFromCameraInfo(bad, &out, &why));
  EXPECT_NE(why.find("fx"), std::string::npos);

  bad = good;
  bad.D[0] = 0.1;
  EXPECT_FALSE(rc::cameraFromCameraInfo(bad, &out, &why));
  EXPECT_NE(why.find("D"), std::string::npos);

  bad = good;
  bad.K[8] = 0.0;
  EXPECT_FALSE(rc::cameraFromCameraInfo(bad, &out, &why));
  EXPECT_NE(why.find("K"), std::string::npos);

  bad = good;
  bad.roi.width = 10;
  EXPECT_FALSE(rc::cameraFromCameraInfo(bad, &out, &why));
  EXPECT_NE(why.find("region"), std::string::npos);

  // An all-zero CameraInfo (as an uninitialised message arrives) is rejected too.
  EXPECT_FALSE(rc::cameraFromCameraInfo(sensor_msgs::CameraInfo(), &out, &why));
}

TEST(Conversions, PoseRoundTripAndRejection) {
  c::Transform T = c::Transform::Identity();
  T.linear() = c::expSO3(Eigen::Vector3d(0.3, -1.0, 2.5));
  T.translation() = Eigen::Vector3d(1.5, -2.0, 7.0);
  const geometry_msgs::Pose pose = rc::poseFromTransform(T);
  EXPECT_GE(pose.orientation.w, 0.0);
  c::Transform back;
  std::string why;
  ASSERT_TRUE(rc::transformFromPose(pose, &back, &why));
  EXPECT_TRUE(back.matrix().isApprox(T.matrix(), 1e-12));

  geometry_msgs::Pose bad = pose;
  bad.position.y = NAN;
  EXPECT_FALSE(rc::transformFromPose(bad, &back, &why));
  EXPECT_NE(why.find("position"), std::string::npos);
  bad = pose;
  bad.orientation.w = bad.orientation.x = bad.orientation.y = bad.orientation.z = 0.0;
  EXPECT_FALSE(rc::transformFromPose(bad, &back, &why));
  EXPECT_NE(why.find("quaternion"), std::string::npos);
}
