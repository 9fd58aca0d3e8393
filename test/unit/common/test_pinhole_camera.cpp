#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "active_mvs/common/pinhole_camera.h"

using active_mvs::common::PinholeCamera;

TEST(PinholeCamera, FromFovMatchesPaperCamera) {
  const PinholeCamera cam = PinholeCamera::fromHorizontalFov(752, 480, M_PI / 2.0);
  EXPECT_TRUE(cam.isValid());
  EXPECT_NEAR(cam.fx(), 376.0, 1e-9);
  EXPECT_DOUBLE_EQ(cam.fx(), cam.fy());
  EXPECT_NEAR(cam.cx(), 375.5, 1e-12);
  EXPECT_NEAR(cam.cy(), 239.5, 1e-12);
  EXPECT_NEAR(cam.horizontalFov(), M_PI / 2.0, 1e-12);
  // About 65 degrees vertical, as the simulator issue states.
  EXPECT_NEAR(cam.verticalFov() * 180.0 / M_PI, 65.1, 0.2);
}

TEST(PinholeCamera, ProjectUnprojectRoundTrip) {
  const PinholeCamera cam(640, 480, 500.0, 510.0, 320.2, 241.7);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0.0, 639.0), v(0.0, 479.0), d(0.1, 50.0);
  for (int i = 0; i < 1000; ++i) {
    const Eigen::Vector2d uv(u(rng), v(rng));
    const double depth = d(rng);
    const Eigen::Vector3d p = cam.unproject(uv, depth);
    EXPECT_NEAR(p.z(), depth, 1e-12);
    const Eigen::Vector2d back = cam.project(p);
    EXPECT_NEAR((back - uv).norm(), 0.0, 1e-9);
    // The bearing points along the same ray.
    EXPECT_NEAR(cam.bearing(uv).dot(p.normalized()), 1.0, 1e-12);
  }
}

TEST(PinholeCamera, KnownProjection) {
  const PinholeCamera cam(100, 80, 50.0, 50.0, 49.5, 39.5);
  const Eigen::Vector2d uv = cam.project(Eigen::Vector3d(1.0, -0.5, 2.0));
  EXPECT_DOUBLE_EQ(uv.x(), 49.5 + 25.0);
  EXPECT_DOUBLE_EQ(uv.y(), 39.5 - 12.5);
  const Eigen::Matrix3d K = cam.K();
  const Eigen::Vector3d h = K * Eigen::Vector3d(1.0, -0.5, 2.0);
  EXPECT_NEAR(h.x() / h.z(), uv.x(), 1e-12);
}

TEST(PinholeCamera, ProjectToImageRejectsBehindAndOutside) {
  const PinholeCamera cam(100, 80, 50.0, 50.0, 49.5, 39.5);
  Eigen::Vector2d uv;
  EXPECT_FALSE(cam.projectToImage(Eigen::Vector3d(0, 0, -1), &uv));
  EXPECT_FALSE(cam.projectToImage(Eigen::Vector3d(0, 0, 0), &uv));
  EXPECT_TRUE(cam.projectToImage(Eigen::Vector3d(0, 0, 1), &uv));
  EXPECT_FALSE(cam.projectToImage(Eigen::Vector3d(10, 0, 1), &uv));
  // Corner pixel centre is inside, but not with a border.
  EXPECT_TRUE(cam.inImage(Eigen::Vector2d(0, 0)));
  EXPECT_FALSE(cam.inImage(Eigen::Vector2d(0, 0), 2.0));
  EXPECT_TRUE(cam.inImage(Eigen::Vector2d(99.4, 79.4)));
  EXPECT_FALSE(cam.inImage(Eigen::Vector2d(99.6, 50)));
}

TEST(PinholeCamera, InvalidNamesTheField) {
  std::string why;
  EXPECT_FALSE(PinholeCamera().isValid(&why));
  EXPECT_NE(why.find("size"), std::string::npos);
  EXPECT_FALSE(PinholeCamera(10, 10, -1.0, 1.0, 5, 5).isValid(&why));
  EXPECT_NE(why.find("fx"), std::string::npos);
  EXPECT_FALSE(PinholeCamera(10, 10, 1.0, NAN, 5, 5).isValid(&why));
  EXPECT_NE(why.find("fy"), std::string::npos);
  EXPECT_FALSE(PinholeCamera(10, 10, 1.0, 1.0, INFINITY, 5).isValid(&why));
  EXPECT_NE(why.find("principal"), std::string::npos);
}

TEST(PinholeCamera, ScaledKeepsRays) {
  const PinholeCamera cam = PinholeCamera::fromHorizontalFov(752, 480, M_PI / 2.0);
  const PinholeCamera half = cam.scaled(0.5);
  EXPECT_EQ(half.width(), 376);
  EXPECT_EQ(half.height(), 240);
  const Eigen::Vector3d p(0.3, -0.2, 4.0);
  const Eigen::Vector2d a = cam.project(p);
  const Eigen::Vector2d b = half.project(p);
  // Pixel-centre convention: (b + 0.5) = 0.5 * (a + 0.5).
  EXPECT_NEAR(b.x() + 0.5, 0.5 * (a.x() + 0.5), 1e-9);
  EXPECT_NEAR(b.y() + 0.5, 0.5 * (a.y() + 0.5), 1e-9);
}
