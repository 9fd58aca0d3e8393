#include <cmath>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "active_mvs/slam/stereo_features.h"

namespace s = active_mvs::slam;
using active_mvs::common::PinholeCamera;

namespace {

const PinholeCamera kCamera = PinholeCamera::fromHorizontalFov(752, 480, M_PI / 2.0);
constexpr double kBaseline = 0.11;

/// A random blob texture (smoothed noise), mono8.
cv::Mat texture(int w, int h, unsigned seed) {
  cv::Mat noise(h, w, CV_8UC1);
  cv::RNG rng(seed);
  rng.fill(noise, cv::RNG::UNIFORM, 0, 256);
  cv::Mat out;
  cv::GaussianBlur(noise, out, cv::Size(0, 0), 1.5);
  cv::normalize(out, out, 0, 255, cv::NORM_MINMAX);
  return out;
}

}  // namespace

TEST(StereoTriangulation, RecoversThePoint) {
  for (const Eigen::Vector3d& p_C :
       {Eigen::Vector3d(0.3, -0.2, 4.0), Eigen::Vector3d(-2, 1, 15), Eigen::Vector3d(0, 0, 40)}) {
    const Eigen::Vector2d uv = kCamera.project(p_C);
    const double u_right = uv.x() - kCamera.fx() * kBaseline / p_C.z();
    const Eigen::Vector3d q = s::triangulateStereo(kCamera, kBaseline, uv, u_right);
    EXPECT_LT((q - p_C).norm(), 1e-9 * p_C.norm());
  }
  // A quarter pixel of disparity error at 10 m is about 6 % of depth: the reason for the
  // sub-pixel refinement.
  const Eigen::Vector3d p(0, 0, 10);
  const Eigen::Vector2d uv = kCamera.project(p);
  const double d = kCamera.fx() * kBaseline / 10.0;
  const double z = s::triangulateStereo(kCamera, kBaseline, uv, uv.x() - d - 0.25).z();
  EXPECT_NEAR(z, 10.0 * d / (d + 0.25), 1e-9);
}

TEST(StereoFeatureExtractor, DepthOfAShiftedTexture) {
  // A fronto-parallel textured plane at z: the right image is the left shifted left by the
  // disparity fx * b / z (sub-pixel, by warpAffine).
  for (double z : {3.0, 8.0}) {
    const double d = kCamera.fx() * kBaseline / z;
    const cv::Mat left = texture(752, 480, 3);
    cv::Mat right;
    const cv::Mat M = (cv::Mat_<double>(2, 3) << 1, 0, -d, 0, 1, 0);
    cv::warpAffine(left, right, M, left.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT);
    s::StereoFeatureExtractor ex(s::StereoFeatureExtractor::Config(), kCamera, kBaseline);
    s::StereoFeatures f;
    std::string why;
    ASSERT_TRUE(ex.extract(left, right, &f, &why)) << why;
    EXPECT_GT(f.size(), 500u);
    EXPECT_GT(f.stereoCount(), f.size() / 2) << "z " << z;
    std::vector<double> err;
    for (std::size_t i = 0; i < f.size(); ++i)
      if (f.depth_m[i] > 0) err.push_back(std::abs(f.depth_m[i] - z) / z);
    std::sort(err.begin(), err.end());
    EXPECT_LT(err[err.size() / 2], 0.02) << "median relative depth error at z " << z;
    EXPECT_LT(err[err.size() * 9 / 10], 0.08) << "90th percentile at z " << z;
  }
}

TEST(StereoFeatureExtractor, RejectsBadImagesAndCopesWithBlankOnes) {
  s::StereoFeatureExtractor ex(s::StereoFeatureExtractor::Config(), kCamera, kBaseline);
  s::StereoFeatures f;
  std::string why;
  const cv::Mat small(240, 376, CV_8UC1, cv::Scalar(0));
  EXPECT_FALSE(ex.extract(small, small, &f, &why));
  EXPECT_NE(why.find("752x480"), std::string::npos) << why;
  const cv::Mat rgb(480, 752, CV_8UC3, cv::Scalar(0, 0, 0));
  EXPECT_FALSE(ex.extract(rgb, rgb, &f, &why));
  const cv::Mat blank(480, 752, CV_8UC1, cv::Scalar(128));
  EXPECT_TRUE(ex.extract(blank, blank, &f, &why));
  EXPECT_EQ(f.size(), 0u);
}

TEST(StereoFeatureExtractor, ConfigChecks) {
  s::StereoFeatureExtractor::Config c;
  EXPECT_TRUE(c.isValid());
  c.max_depth_m = 0.1;
  std::string why;
  EXPECT_FALSE(c.isValid(&why));
  EXPECT_NE(why.find("max_depth_m"), std::string::npos);
}
