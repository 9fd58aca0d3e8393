#include <cmath>

#include <gtest/gtest.h>

#include "active_mvs/common/image.h"

namespace c = active_mvs::common;

TEST(Image, BilinearInterpolatesBothTypes) {
  cv::Mat m8(2, 2, CV_8U);
  m8.at<uchar>(0, 0) = 0;
  m8.at<uchar>(0, 1) = 100;
  m8.at<uchar>(1, 0) = 200;
  m8.at<uchar>(1, 1) = 40;
  EXPECT_FLOAT_EQ(c::bilinear(m8, 0.f, 0.f), 0.f);
  EXPECT_FLOAT_EQ(c::bilinear(m8, 0.5f, 0.f), 50.f);
  EXPECT_FLOAT_EQ(c::bilinear(m8, 0.5f, 0.5f), 85.f);
  cv::Mat m32;
  m8.convertTo(m32, CV_32F);
  EXPECT_FLOAT_EQ(c::bilinear(m32, 0.25f, 0.75f), 0.25f * (0.75f * 0 + 0.25f * 100) +
                                                     0.75f * (0.75f * 200 + 0.25f * 40));
}

TEST(Image, GrayConversionAndErrors) {
  cv::Mat bgr(4, 4, CV_8UC3, cv::Scalar(255, 0, 0));  // pure blue in BGR
  std::string why;
  const cv::Mat g = c::toGray8(bgr, false, &why);
  ASSERT_FALSE(g.empty());
  EXPECT_EQ(g.type(), CV_8U);
  EXPECT_NEAR(g.at<uchar>(0, 0), 29, 1);  // 0.114 * 255
  const cv::Mat g_rgb = c::toGray8(bgr, true, &why);
  EXPECT_NEAR(g_rgb.at<uchar>(0, 0), 76, 1);  // 0.299 * 255 (red in RGB order)
  EXPECT_TRUE(c::toGray8(cv::Mat(), false, &why).empty());
  EXPECT_NE(why.find("empty"), std::string::npos);
  EXPECT_TRUE(c::toGray8(cv::Mat(2, 2, CV_16U), false, &why).empty());
  EXPECT_NE(why.find("8-bit"), std::string::npos);
}

TEST(Image, GradientAndBlank) {
  cv::Mat ramp(5, 5, CV_8U);
  for (int y = 0; y < 5; ++y)
    for (int x = 0; x < 5; ++x) ramp.at<uchar>(y, x) = static_cast<uchar>(10 * x);
  const cv::Mat g = c::gradientMagnitude(ramp);
  EXPECT_FLOAT_EQ(g.at<float>(2, 2), 10.f);
  EXPECT_FLOAT_EQ(g.at<float>(0, 2), 0.f);
  EXPECT_FALSE(c::isBlank(ramp));
  EXPECT_TRUE(c::isBlank(cv::Mat(5, 5, CV_8U, cv::Scalar(0))));
  EXPECT_TRUE(c::isBlank(cv::Mat()));
}

TEST(Image, ColorizeMasksNonFinite) {
  cv::Mat v(1, 3, CV_32F);
  v.at<float>(0, 0) = 0.f;
  v.at<float>(0, 1) = NAN;
  v.at<float>(0, 2) = 1.f;
  const cv::Mat c3 = c::colorize(v, 0.f, 1.f);
  ASSERT_EQ(c3.type(), CV_8UC3);
  EXPECT_EQ(c3.at<cv::Vec3b>(0, 1), cv::Vec3b(0, 0, 0));
  EXPECT_NE(c3.at<cv::Vec3b>(0, 0), c3.at<cv::Vec3b>(0, 2));
}
