#include <cmath>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "active_mvs/depth/depth_filter.h"
#include "active_mvs/depth/synthetic_views.h"

namespace c = active_mvs::common;
namespace d = active_mvs::depth;

namespace {

// A small camera keeps the test fast.
c::PinholeCamera smallCamera() { return c::PinholeCamera::fromHorizontalFov(188, 120, M_PI / 2); }

// A textured wall at y = 6 m (normal -y), tilted a little so depth varies over the image.
std::vector<d::TexturedRect> wall() {
  d::TexturedRect r;
  r.origin_W = Eigen::Vector3d(-10, 6, -6);
  r.axis_u_W = Eigen::Vector3d(20, 2, 0);
  r.axis_v_W = Eigen::Vector3d(0, 0, 12);
  r.texel_m = 0.05;
  return {r};
}

}  // namespace

TEST(BayesianUpdate, MatchesHandComputedValues) {
  // mu = 5, sigma2 = 1, a = b = 10; measurement x = 5.5 with tau2 = 0.25; range 10 m.
  // s2 = 1 / (1 + 4) = 0.2, m = 0.2 * (5 + 22) = 5.4,
  // C1 ~ 0.5 * N(0.5; 0, 1.25) = 0.5 * exp(-0.1) / sqrt(2 pi 1.25) = 0.160875,
  // C2 = 0.5 / 10 = 0.05 -> normalised C1 = 0.763520, C2 = 0.236480;
  // mu' = C1 m + C2 mu = 5.305408; sigma2' = C1 (0.2 + 29.16) + C2 (1 + 25) - mu'^2 = 0.418073;
  // f = (11 C1 + 10 C2) / 21, e = (132 C1 + 110 C2) / 462 -> a' = 10.38838, b' = 9.87971.
  d::PixelEstimate est{5.0, 1.0, 10.0, 10.0};
  ASSERT_TRUE(d::bayesianUpdate(5.5, 0.25, 10.0, &est));
  EXPECT_NEAR(est.mu, 5.305408, 1e-5);
  EXPECT_NEAR(est.sigma2, 0.418073, 1e-5);
  EXPECT_NEAR(est.a, 10.38838, 1e-4);
  EXPECT_NEAR(est.b, 9.87971, 1e-4);
}

TEST(BayesianUpdate, OutlierRaisesB) {
  d::PixelEstimate est{5.0, 0.01, 10.0, 10.0};
  const double b0 = est.b;
  ASSERT_TRUE(d::bayesianUpdate(9.0, 0.01, 10.0, &est));
  EXPECT_NEAR(est.mu, 5.0, 1e-6);  // an outlier leaves the mean where it was
  EXPECT_GT(est.b, b0);
  EXPECT_LT(est.a / (est.a + est.b), 0.5);
}

TEST(BayesianUpdate, RepeatedInliersConverge) {
  d::PixelEstimate est{10.0, 9.0, 10.0, 10.0};
  for (int i = 0; i < 20; ++i) ASSERT_TRUE(d::bayesianUpdate(7.0, 0.04, 20.0, &est));
  EXPECT_NEAR(est.mu, 7.0, 0.01);
  EXPECT_LT(est.sigma2, 0.01);
  EXPECT_GT(est.a / (est.a + est.b), 0.7);
}

TEST(DepthFilter, ConfigValidation) {
  d::DepthFilter::Config cfg;
  std::string why;
  EXPECT_TRUE(cfg.isValid(&why)) << why;
  cfg.theta_outlier = 0.9;
  EXPECT_FALSE(cfg.isValid(&why));
  EXPECT_NE(why.find("theta_outlier"), std::string::npos);
}

// Sources on a circle around the wall centre (0, 6, 0), 6-20 degrees of parallax, each one
// filter update; stats.matched > 0 expected of each when check_matched.
void updateFromAroundTheWall(const c::PinholeCamera& cam, const std::vector<d::TexturedRect>& rects,
                             const c::Transform& T_W_R, d::DepthFilter* filter, bool check_matched) {
  for (int i = 0; i < 8; ++i) {
    const double ang = (i % 2 == 0 ? 1 : -1) * (6.0 + 2.0 * i) * M_PI / 180.0;
    const Eigen::Vector3d target(0, 6, 0);
    const Eigen::Vector3d c_W =
        target + 6.0 * Eigen::Vector3d(std::sin(ang), -std::cos(ang), 0.05 * (i % 3));
    const c::Transform T_W_S = d::lookAt(c_W, target);
    const auto stats = filter->update(d::renderRects(cam, T_W_S, rects).image, T_W_S.inverse() * T_W_R);
    if (check_matched) {
      EXPECT_GT(stats.matched, 0);
    }
  }
}

// (converged pixels, those of them within 2 % of the true depth).
std::pair<int, int> convergedAndGood(const d::DepthFilter& filter, const cv::Mat& truth_m) {
  int converged = 0, good = 0;
  for (int y = 0; y < truth_m.rows; ++y) {
    for (int x = 0; x < truth_m.cols; ++x) {
      if (filter.state().at<uchar>(y, x) != d::kConverged) continue;
      ++converged;
      const float truth = truth_m.at<float>(y, x);
      if (std::abs(filter.mu().at<float>(y, x) - truth) < 0.02 * truth) ++good;
    }
  }
  return {converged, good};
}

TEST(DepthFilter, RecoversTexturedPlane) {
  const c::PinholeCamera cam = smallCamera();
  const auto rects = wall();
  const c::Transform T_W_R = d::lookAt(Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0, 6, 0));
  const d::SyntheticView ref = d::renderRects(cam, T_W_R, rects);
  d::DepthFilter::Config cfg;
  cfg.theta_var_m2 = 0.04;  // sigma < 0.2 m at 7 m: a 188 px wide camera is coarse
  d::DepthFilter filter(cfg, cam, ref.image, 1.0, 30.0);
  const int active0 = filter.countState(d::kActive);
  EXPECT_GT(active0, cam.width() * cam.height() / 2);
  updateFromAroundTheWall(cam, rects, T_W_R, &filter, true);
  const auto [converged, good] = convergedAndGood(filter, ref.depth_m);
  EXPECT_GT(converged, 0.5 * active0);
  EXPECT_GT(good, 0.97 * converged);
}

// The ZNCC has one code path per patch width (8-lane words for 3x3 to 7x7, two words for
// 9x9 and 11x11) and the bilinear refinement its own: each recovers the wall.
TEST(DepthFilter, RecoversTexturedPlaneWithEveryPatchSizeAndBilinearRefinement) {
  const c::PinholeCamera cam = smallCamera();
  const auto rects = wall();
  const c::Transform T_W_R = d::lookAt(Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0, 6, 0));
  const d::SyntheticView ref = d::renderRects(cam, T_W_R, rects);
  for (const int half : {1, 3, 4, 5}) {
    for (const bool bilinear : {false, true}) {
      SCOPED_TRACE("patch_half_px " + std::to_string(half) + (bilinear ? ", bilinear" : ""));
      d::DepthFilter::Config cfg;
      cfg.theta_var_m2 = 0.04;
      cfg.patch_half_px = half;
      cfg.bilinear_refinement = bilinear;
      d::DepthFilter filter(cfg, cam, ref.image, 1.0, 30.0);
      const int active0 = filter.countState(d::kActive);
      updateFromAroundTheWall(cam, rects, T_W_R, &filter, false);
      const auto [converged, good] = convergedAndGood(filter, ref.depth_m);
      EXPECT_GT(converged, 0.5 * active0);
      // 93-99 % measured (the same before the ZNCC became a dot product with precomputed
      // source norms); the 5x5 default above asks 97 %.
      EXPECT_GT(good, 0.9 * converged);
    }
  }
}

TEST(DepthFilter, EpipolarSearchFindsTheTrueDepthInOneUpdate) {
  // One source with a pure sideways baseline: the match and its triangulated depth
  // must land within one pixel of disparity of the truth.
  const c::PinholeCamera cam = smallCamera();
  const auto rects = wall();
  const c::Transform T_W_R = d::lookAt(Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0, 6, 0));
  c::Transform T_W_S = T_W_R;
  T_W_S.translation() += T_W_R.linear().col(0) * 0.8;  // 0.8 m to the right
  const d::SyntheticView ref = d::renderRects(cam, T_W_R, rects);
  const d::SyntheticView src = d::renderRects(cam, T_W_S, rects);
  d::DepthFilter::Config cfg;
  cfg.coarse_threshold_px = 8;  // exercise the half-resolution search
  d::DepthFilter filter(cfg, cam, ref.image, 0.5, 60.0);
  const auto stats = filter.update(src.image, T_W_S.inverse() * T_W_R);
  EXPECT_GT(stats.coarse_searched, 0);  // the prior range is wide: coarse-to-fine
  EXPECT_GT(stats.matched, stats.searched / 2);
  int close = 0, measured = 0;
  for (int y = 0; y < cam.height(); ++y) {
    for (int x = 0; x < cam.width(); ++x) {
      if (filter.measurementCount().at<uchar>(y, x) == 0) continue;
      ++measured;
      const double truth = ref.depth_m.at<float>(y, x);
      const double tau = truth * truth / (cam.fx() * 0.8);  // one pixel of disparity
      // The first measurement sets the mean: within a pixel of disparity of the truth.
      if (std::abs(filter.mu().at<float>(y, x) - truth) < tau) ++close;
    }
  }
  EXPECT_GT(measured, 0);
  EXPECT_GT(close, 0.9 * measured);
}

TEST(DepthFilter, SourceBehindDoesNothing) {
  const c::PinholeCamera cam = smallCamera();
  const auto rects = wall();
  const c::Transform T_W_R = d::lookAt(Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0, 6, 0));
  const d::SyntheticView ref = d::renderRects(cam, T_W_R, rects);
  d::DepthFilter filter(d::DepthFilter::Config(), cam, ref.image, 1.0, 30.0);
  // Source looking away from the wall.
  const c::Transform T_W_S = d::lookAt(Eigen::Vector3d(0, -1, 0), Eigen::Vector3d(0, -7, 0));
  const auto stats = filter.update(ref.image, T_W_S.inverse() * T_W_R);
  EXPECT_EQ(stats.matched, 0);
}
