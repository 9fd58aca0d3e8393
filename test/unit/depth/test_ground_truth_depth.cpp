#include <cmath>
#include <limits>

#include <gtest/gtest.h>

#include "active_mvs/depth/ground_truth_depth.h"

namespace active_mvs {
namespace depth {
namespace {

TEST(GroundTruthDepth, InRangePixelsAreConvergedTheRestHaveNoDepth) {
  cv::Mat d(2, 3, CV_32FC1);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float inf = std::numeric_limits<float>::infinity();
  d.at<float>(0, 0) = 3.0f;   // kept
  d.at<float>(0, 1) = nan;    // sky
  d.at<float>(0, 2) = inf;    // sky, as infinity
  d.at<float>(1, 0) = 0.2f;   // nearer than min_depth
  d.at<float>(1, 1) = 90.0f;  // farther than max_depth
  d.at<float>(1, 2) = 80.0f;  // the range's end, kept
  GroundTruthDepthConfig config;
  ProcessedDepth out;
  std::string why;
  ASSERT_TRUE(groundTruthDepth(d, config, &out, &why)) << why;
  EXPECT_EQ(out.converged, 2);
  EXPECT_EQ(out.interpolated, 0);
  EXPECT_FLOAT_EQ(out.depth_m.at<float>(0, 0), 3.0f);
  EXPECT_FLOAT_EQ(out.variance_m2.at<float>(0, 0), 1e-4f);
  EXPECT_EQ(out.flags.at<std::uint8_t>(0, 0), kFlagConverged);
  EXPECT_FLOAT_EQ(out.depth_m.at<float>(1, 2), 80.0f);
  for (auto [y, x] : {std::pair{0, 1}, {0, 2}, {1, 0}, {1, 1}}) {
    EXPECT_TRUE(std::isnan(out.depth_m.at<float>(y, x))) << y << "," << x;
    EXPECT_TRUE(std::isnan(out.variance_m2.at<float>(y, x)));
    EXPECT_EQ(out.flags.at<std::uint8_t>(y, x), 0);
  }
}

TEST(GroundTruthDepth, RejectsOtherTypesAndBadConfig) {
  ProcessedDepth out;
  std::string why;
  EXPECT_FALSE(groundTruthDepth(cv::Mat(), GroundTruthDepthConfig{}, &out, &why));
  EXPECT_FALSE(groundTruthDepth(cv::Mat(2, 2, CV_64FC1, cv::Scalar(1.0)), GroundTruthDepthConfig{},
                                &out, &why));
  EXPECT_NE(why.find("CV_32FC1"), std::string::npos);
  GroundTruthDepthConfig bad;
  bad.variance_m2 = 0.0;
  EXPECT_FALSE(bad.isValid(&why));
  EXPECT_NE(why.find("variance_m2"), std::string::npos);
}

}  // namespace
}  // namespace depth
}  // namespace active_mvs
