// ros_conv::imageFromMsg: the images of a DepthMap, round trip and rejection.
#include <limits>

#include <cv_bridge/cv_bridge.h>
#include <gtest/gtest.h>
#include <sensor_msgs/image_encodings.h>

#include "active_mvs/ros/image_conversions.h"

namespace rc = active_mvs::ros_conv;
namespace enc = sensor_msgs::image_encodings;

namespace {
sensor_msgs::Image toMsg(const cv::Mat& m, const std::string& encoding) {
  return *cv_bridge::CvImage(std_msgs::Header(), encoding, m).toImageMsg();
}
}  // namespace

TEST(ImageConversions, DepthAndFlagsRoundTrip) {
  cv::Mat depth(3, 4, CV_32FC1);
  for (int i = 0; i < 12; ++i) depth.at<float>(i / 4, i % 4) = 0.5f * i;
  depth.at<float>(1, 2) = std::numeric_limits<float>::quiet_NaN();
  cv::Mat out;
  std::string why;
  ASSERT_TRUE(rc::imageFromMsg(toMsg(depth, enc::TYPE_32FC1), "depth", {enc::TYPE_32FC1},
                               enc::TYPE_32FC1, &out, &why))
      << why;
  ASSERT_EQ(out.type(), CV_32FC1);
  ASSERT_EQ(out.size(), depth.size());
  for (int i = 0; i < 12; ++i) {
    if (i == 6) {
      EXPECT_TRUE(std::isnan(out.at<float>(1, 2)));
    } else {
      EXPECT_EQ(out.at<float>(i / 4, i % 4), depth.at<float>(i / 4, i % 4));
    }
  }
  // Flags as mono8 or as 8UC1 (kept as it is).
  const cv::Mat flags(2, 5, CV_8UC1, cv::Scalar(3));
  for (const std::string& e : {enc::MONO8, enc::TYPE_8UC1}) {
    ASSERT_TRUE(rc::imageFromMsg(toMsg(flags, e), "flags", {enc::MONO8, enc::TYPE_8UC1},
                                 enc::MONO8, &out, &why))
        << e << ": " << why;
    EXPECT_EQ(out.type(), CV_8UC1);
    EXPECT_EQ(cv::countNonZero(out != flags), 0) << e;
  }
  // A colour reference image converted to RGB.
  cv::Mat bgr(2, 2, CV_8UC3, cv::Scalar(10, 20, 30));
  ASSERT_TRUE(rc::imageFromMsg(toMsg(bgr, enc::BGR8), "image", {enc::MONO8, enc::BGR8, enc::RGB8},
                               enc::RGB8, &out, &why))
      << why;
  EXPECT_EQ(out.at<cv::Vec3b>(0, 0), cv::Vec3b(30, 20, 10));
}

TEST(ImageConversions, BadImagesAreRejectedWithTheirName) {
  const cv::Mat depth(3, 4, CV_32FC1, cv::Scalar(1.0));
  cv::Mat out(1, 1, CV_8UC1);
  std::string why;
  // Wrong encoding.
  EXPECT_FALSE(rc::imageFromMsg(toMsg(cv::Mat(3, 4, CV_16UC1, cv::Scalar(1)), enc::TYPE_16UC1),
                                "depth", {enc::TYPE_32FC1}, enc::TYPE_32FC1, &out, &why));
  EXPECT_NE(why.find("depth has encoding '16UC1'"), std::string::npos) << why;
  EXPECT_TRUE(out.empty());
  // Empty.
  sensor_msgs::Image empty;
  empty.encoding = enc::TYPE_32FC1;
  EXPECT_FALSE(rc::imageFromMsg(empty, "variance", {enc::TYPE_32FC1}, enc::TYPE_32FC1, &out, &why));
  EXPECT_NE(why.find("variance is empty"), std::string::npos) << why;
  // Data shorter than the declared size, and a step shorter than a row.
  sensor_msgs::Image short_data = toMsg(depth, enc::TYPE_32FC1);
  short_data.data.resize(short_data.data.size() - 1);
  EXPECT_FALSE(
      rc::imageFromMsg(short_data, "depth", {enc::TYPE_32FC1}, enc::TYPE_32FC1, &out, &why));
  EXPECT_NE(why.find("47 bytes for 4x3 (step 16)"), std::string::npos) << why;
  sensor_msgs::Image short_step = toMsg(depth, enc::TYPE_32FC1);
  short_step.step = 12;
  EXPECT_FALSE(
      rc::imageFromMsg(short_step, "depth", {enc::TYPE_32FC1}, enc::TYPE_32FC1, &out, &why));
  EXPECT_NE(why.find("step 12"), std::string::npos) << why;
  // A null reason pointer is allowed.
  EXPECT_FALSE(rc::imageFromMsg(empty, "depth", {enc::TYPE_32FC1}, enc::TYPE_32FC1, &out, nullptr));
}
