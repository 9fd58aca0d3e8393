#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "active_mvs/depth/post_processing.h"
#include "active_mvs/depth/synthetic_views.h"
#include "active_mvs/depth/tv_regularizer.h"

namespace c = active_mvs::common;
namespace d = active_mvs::depth;

namespace {
const float kNaN = std::numeric_limits<float>::quiet_NaN();

// Depth of the plane 1/d = a u + b v + c over the image (a tilted wall, 5-8 m).
cv::Mat planeDepth(int cols, int rows) {
  cv::Mat m(rows, cols, CV_32F);
  for (int y = 0; y < rows; ++y)
    for (int x = 0; x < cols; ++x) m.at<float>(y, x) = 1.f / (0.2f - 0.0004f * x - 0.0002f * y);
  return m;
}
}  // namespace

TEST(TvRegularizer, LowersTheEnergyAndTheError) {
  const cv::Mat truth = planeDepth(96, 64);
  cv::Mat f = truth.clone();
  std::mt19937 rng(3);
  std::normal_distribution<float> noise(0.f, 0.1f);
  for (int y = 0; y < f.rows; ++y)
    for (int x = 0; x < f.cols; ++x) f.at<float>(y, x) += noise(rng);
  const cv::Mat w(f.size(), CV_32F, cv::Scalar(1.f));
  d::TvRegularizer::Config cfg;
  cfg.iterations = 200;
  cfg.lambda = 5.0;
  d::TvRegularizer tv(cfg);
  const cv::Mat u = tv.regularize(f, w, cv::Mat());
  EXPECT_LT(tv.energy(u, f, w, cv::Mat()), 0.5 * tv.energy(f, f, w, cv::Mat()));
  EXPECT_LT(cv::norm(u, truth), 0.5 * cv::norm(f, truth));
}

TEST(TvRegularizer, FillsPixelsWithoutData) {
  const cv::Mat truth = planeDepth(64, 48);
  cv::Mat w(truth.size(), CV_32F, cv::Scalar(1.f));
  w(cv::Rect(20, 20, 8, 8)).setTo(0.f);
  d::TvRegularizer::Config cfg;
  cfg.iterations = 300;
  const cv::Mat u = d::TvRegularizer(cfg).regularize(truth, w, cv::Mat());
  EXPECT_NEAR(u.at<float>(24, 24), truth.at<float>(24, 24), 0.05);
}

// The row bands on threads wait for each other where the serial order needs it: the same
// result, bit for bit, for any number of threads (also with edge weights and data holes).
TEST(TvRegularizer, SameResultOnAnyNumberOfThreads) {
  const cv::Mat truth = planeDepth(96, 80);
  cv::Mat f = truth.clone();
  std::mt19937 rng(5);
  std::normal_distribution<float> noise(0.f, 0.1f);
  std::uniform_real_distribution<float> unit(0.f, 1.f);
  cv::Mat w(f.size(), CV_32F), g(f.size(), CV_32F);
  for (int y = 0; y < f.rows; ++y) {
    for (int x = 0; x < f.cols; ++x) {
      f.at<float>(y, x) += noise(rng);
      w.at<float>(y, x) = unit(rng) < 0.3f ? 0.f : unit(rng);
      g.at<float>(y, x) = std::exp(-3.f * unit(rng));
    }
  }
  d::TvRegularizer::Config cfg;
  cfg.iterations = 40;
  cfg.num_threads = 1;
  const cv::Mat u1 = d::TvRegularizer(cfg).regularize(f, w, g);
  for (const int threads : {2, 3, 5}) {
    cfg.num_threads = threads;
    const cv::Mat un = d::TvRegularizer(cfg).regularize(f, w, g);
    EXPECT_EQ(cv::norm(un, u1, cv::NORM_INF), 0.0) << threads << " threads";
  }
}

// Iterating only around the pixels that are needed gives them the same values.
TEST(TvRegularizer, NeededRegionGetsTheFullImageValues) {
  const cv::Mat truth = planeDepth(120, 90);
  cv::Mat f = truth.clone(), w(f.size(), CV_32F), g(f.size(), CV_32F);
  std::mt19937 rng(7);
  std::normal_distribution<float> noise(0.f, 0.1f);
  std::uniform_real_distribution<float> unit(0.f, 1.f);
  for (int y = 0; y < f.rows; ++y) {
    for (int x = 0; x < f.cols; ++x) {
      f.at<float>(y, x) += noise(rng);
      w.at<float>(y, x) = unit(rng) < 0.5f ? 0.f : 1.f;
      g.at<float>(y, x) = std::exp(-2.f * unit(rng));
    }
  }
  d::TvRegularizer::Config cfg;
  cfg.iterations = 20;
  const d::TvRegularizer tv(cfg);
  const cv::Mat full = tv.regularize(f, w, g);
  for (const cv::Rect& r : {cv::Rect(40, 30, 20, 15), cv::Rect(0, 0, 10, 10),
                            cv::Rect(100, 70, 30, 30), cv::Rect(5, 40, 110, 5)}) {
    const cv::Rect in = r & cv::Rect(0, 0, f.cols, f.rows);
    const cv::Mat part = tv.regularize(f, w, g, r);
    EXPECT_EQ(cv::norm(part(in), full(in), cv::NORM_INF), 0.0) << r;
  }
}

TEST(PostProcessor, PlanarityOfPlanarAndNonPlanarPatches) {
  d::PostProcessor post;
  const cv::Mat plane = planeDepth(96, 64);
  d::SupportTriangle tri;
  const Eigen::Vector2f uv[3] = {{10, 10}, {80, 15}, {40, 55}};
  for (int k = 0; k < 3; ++k) {
    tri.uv[k] = uv[k];
    tri.depth_m[k] = plane.at<float>(static_cast<int>(uv[k].y()), static_cast<int>(uv[k].x()));
  }
  EXPECT_NEAR(post.planarity(tri, plane), 1.0, 1e-9);
  // A bump in the middle of the triangle: 30 cm over a 20 x 20 px square.
  cv::Mat bumpy = plane.clone();
  bumpy(cv::Rect(35, 22, 20, 20)) += 0.3f;
  const double f_pl = post.planarity(tri, bumpy);
  EXPECT_LT(f_pl, 0.95);
  EXPECT_GT(f_pl, 0.5);
  // A depth step (a corner of a building) through the triangle.
  cv::Mat step = plane.clone();
  step(cv::Rect(48, 0, 48, 64)) += 2.f;
  EXPECT_LT(post.planarity(tri, step), 0.8);
}

TEST(PostProcessor, RemovesIsolatedOutliers) {
  cv::Mat depth = planeDepth(40, 30);
  depth.at<float>(15, 20) = 20.f;  // a spike
  cv::Mat lonely(depth.size(), CV_32F, cv::Scalar(kNaN));
  lonely.at<float>(5, 5) = 6.f;  // one depth with no neighbours
  d::PostProcessor post;
  EXPECT_EQ(post.removeOutliers(&depth), 1);
  EXPECT_TRUE(std::isnan(depth.at<float>(15, 20)));
  EXPECT_TRUE(std::isfinite(depth.at<float>(15, 21)));
  EXPECT_EQ(post.removeOutliers(&lonely), 1);
}

TEST(PostProcessor, InterpolatesPlanarHolesOnly) {
  const c::PinholeCamera cam = c::PinholeCamera::fromHorizontalFov(160, 120, M_PI / 2);
  // A textured wall at 6 m: converged depth everywhere but in two holes.
  d::TexturedRect r;
  r.origin_W = Eigen::Vector3d(-10, 6, -6);
  r.axis_u_W = Eigen::Vector3d(20, 0, 0);
  r.axis_v_W = Eigen::Vector3d(0, 0, 12);
  const c::Transform T_W_C = d::lookAt(Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0, 6, 0));
  const d::SyntheticView view = d::renderRects(cam, T_W_C, {r});
  cv::Mat depth = view.depth_m.clone();
  depth(cv::Rect(30, 30, 20, 20)).setTo(kNaN);
  depth(cv::Rect(100, 60, 16, 30)).setTo(kNaN);
  const cv::Mat var(depth.size(), CV_32F, cv::Scalar(0.0004f));
  d::PostProcessor::Config cfg;
  cfg.grid_cell_px = 16;
  cfg.max_edge_m = 4.0;  // 16 px cells are 1.2 m apart at 6 m on this small camera
  d::PostProcessor post(cfg);
  const d::ProcessedDepth out = post.process(depth, var, view.image, cam);
  EXPECT_GT(out.interpolated, 0.9 * (400 + 480));
  EXPECT_NE(out.flags.at<uchar>(40, 40) & d::kFlagInterpolated, 0);
  EXPECT_NEAR(out.depth_m.at<float>(40, 40), view.depth_m.at<float>(40, 40),
              0.01 * view.depth_m.at<float>(40, 40));
  EXPECT_EQ(out.flags.at<uchar>(5, 5), d::kFlagConverged);
  EXPECT_FLOAT_EQ(out.variance_m2.at<float>(40, 40), static_cast<float>(cfg.theta_var_m2));
  int planar = 0;
  for (const auto& t : out.triangles) planar += t.planar;
  EXPECT_GT(planar, 0);

  // Two walls at very different depths side by side: triangles across the gap have a
  // long 3D edge and are not used.
  cv::Mat two = view.depth_m.clone();
  two(cv::Rect(80, 0, 80, 120)) += 8.f;
  two(cv::Rect(70, 40, 20, 20)).setTo(kNaN);
  const d::ProcessedDepth out2 = post.process(two, var, view.image, cam);
  int long_edges = 0;
  for (const auto& t : out2.triangles) long_edges += t.long_edge;
  EXPECT_GT(long_edges, 0);
  for (int y = 40; y < 60; ++y) {
    for (int x = 70; x < 90; ++x) {
      const float v = out2.depth_m.at<float>(y, x);
      if (std::isfinite(v)) {
        // Whatever was filled lies on one of the two walls, not in between.
        const float a = view.depth_m.at<float>(y, x);
        EXPECT_TRUE(std::abs(v - a) < 0.5f || std::abs(v - a - 8.f) < 0.5f)
            << x << "," << y << ": " << v;
      }
    }
  }
}

TEST(PostProcessor, SurfelWeights) {
  d::PostProcessor::Config cfg;
  cfg.sigma_max_m = 1.0;
  cfg.theta_var_m2 = 0.01;
  d::PostProcessor post(cfg);
  EXPECT_DOUBLE_EQ(post.surfelWeight(0.04, d::kFlagConverged), 0.8);
  EXPECT_DOUBLE_EQ(post.surfelWeight(123.0, d::kFlagInterpolated), 0.9);
  EXPECT_DOUBLE_EQ(post.surfelWeight(0.04, 0), 0.0);
  EXPECT_DOUBLE_EQ(post.surfelWeight(4.0, d::kFlagConverged), 0.0);
}
