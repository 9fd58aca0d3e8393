// Renderer tests: projection against the PinholeCamera, depth against analytic depth,
// texture orientation, stereo rig, noise, and the procedural scenes' texture contrast.
#include <cmath>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "active_mvs/sim/renderer.h"
#include "active_mvs/sim/scene.h"

namespace active_mvs {
namespace sim {
namespace {

using common::PinholeCamera;
using common::Transform;

/// A scene with one quad (corners in world, counter-clockwise) and an optional texture
/// whose (0, 0) is at corner 0, (1, 0) at corner 1, (1, 1) at corner 2.
Scene quadScene(const std::vector<Eigen::Vector3f>& corners, const cv::Mat& texture_rgb) {
  Scene scene;
  scene.name = "quad";
  scene.bounding_box_W.min_W = Eigen::Vector3d::Constant(-100);
  scene.bounding_box_W.max_W = Eigen::Vector3d::Constant(100);
  scene.sky_rgb.setZero();
  Mesh m;
  m.name = "quad";
  const Eigen::Vector3f n = (corners[1] - corners[0]).cross(corners[2] - corners[0]).normalized();
  const std::vector<Eigen::Vector2f> uv = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
  for (int i = 0; i < 4; ++i) {
    m.positions_W.push_back(corners[i]);
    m.normals_W.push_back(n);
    m.uvs.push_back(uv[i]);
  }
  m.indices = {0, 1, 2, 0, 2, 3};
  m.color_rgb.setOnes();
  if (!texture_rgb.empty()) {
    scene.textures.push_back(Texture{"test", texture_rgb});
    m.texture = 0;
  }
  scene.meshes.push_back(m);
  scene.updateTargetBox();
  return scene;
}

/// Full white light, no shading: the rendered value is the texture times the colour.
Renderer::Config flatConfig(bool rgb) {
  Renderer::Config c;
  c.rgb = rgb;
  c.ambient = 1.0;
  c.diffuse = 0.0;
  c.mipmaps = false;
  return c;
}

/// Signed distance of p to the left of the directed edge a -> b (image coordinates).
double edgeDistance(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& p) {
  const Eigen::Vector2d d = (b - a).normalized();
  return d.x() * (p.y() - a.y()) - d.y() * (p.x() - a.x());
}

TEST(Renderer, QuadCoversExactlyThePixelsWhoseCentresProjectInside) {
  // An off-centre principal point and fx != fy exercise every term of the projection.
  const PinholeCamera camera(96, 64, 70.0, 66.0, 41.3, 29.8);
  // A camera tilted and moved away from the origin.
  Transform T_W_C = Transform::Identity();
  T_W_C.linear() = (Eigen::AngleAxisd(0.2, Eigen::Vector3d::UnitY()) *
                    Eigen::AngleAxisd(-0.1, Eigen::Vector3d::UnitX()))
                       .toRotationMatrix();
  T_W_C.translation() << 0.3, -0.2, 0.5;
  // A quad about 4 m in front of the camera, in camera coordinates, then to world.
  std::vector<Eigen::Vector3d> corners_C = {
      {-1.1, -0.7, 4.0}, {0.9, -0.8, 4.4}, {1.0, 0.6, 4.6}, {-1.0, 0.75, 4.1}};
  std::vector<Eigen::Vector3f> corners_W;
  std::vector<Eigen::Vector2d> uv;
  for (const auto& p : corners_C) {
    corners_W.push_back((T_W_C * p).cast<float>());
    uv.push_back(camera.project(p));
  }
  // The quad is planar only if its 4th corner lies in the plane of the first three: use
  // two triangles (0,1,2) and (0,2,3); each is planar and rasterised exactly.
  const Scene scene = quadScene(corners_W, cv::Mat());
  std::string why;
  auto renderer = Renderer::create(camera, scene, flatConfig(false), &why);
  ASSERT_TRUE(renderer) << why;
  const RenderedView view = renderer->render(T_W_C);
  ASSERT_EQ(view.image.type(), CV_8UC1);
  ASSERT_EQ(view.image.rows, 64);
  ASSERT_EQ(view.image.cols, 96);
  int checked = 0;
  for (int v = 0; v < camera.height(); ++v) {
    for (int u = 0; u < camera.width(); ++u) {
      const Eigen::Vector2d p(u, v);
      // Inside the union of the two triangles; skip pixels within 0.02 px of any edge.
      // In image coordinates (y down) the corners run clockwise, so inside is d < 0.
      auto insideTri = [&](int a, int b, int c, double* margin) {
        const double d0 = edgeDistance(uv[a], uv[b], p);
        const double d1 = edgeDistance(uv[b], uv[c], p);
        const double d2 = edgeDistance(uv[c], uv[a], p);
        *margin = std::min({std::fabs(d0), std::fabs(d1), std::fabs(d2)});
        return (d0 < 0 && d1 < 0 && d2 < 0) || (d0 > 0 && d1 > 0 && d2 > 0);
      };
      double m0 = 0, m1 = 0;
      const bool in0 = insideTri(0, 1, 2, &m0);
      const bool in1 = insideTri(0, 2, 3, &m1);
      const bool inside = in0 || in1;
      const double margin = in0 ? (in1 ? 1.0 : m0) : (in1 ? m1 : std::min(m0, m1));
      if (margin < 0.02) continue;
      ++checked;
      const int value = view.image.at<uchar>(v, u);
      if (inside) {
        EXPECT_EQ(value, 255) << "pixel (" << u << ", " << v << ") should be on the quad";
      } else {
        EXPECT_EQ(value, 0) << "pixel (" << u << ", " << v << ") should be sky";
      }
    }
  }
  EXPECT_GT(checked, 96 * 64 * 9 / 10);
}

TEST(Renderer, DepthMatchesTheAnalyticPlaneDepth) {
  const PinholeCamera camera = PinholeCamera::fromHorizontalFov(80, 50, M_PI / 2);
  // A slanted plane through (0, 0, 6) with normal n_C, seen from the identity camera.
  const Eigen::Vector3d n_C = Eigen::Vector3d(0.3, -0.2, -1.0).normalized();
  const Eigen::Vector3d p0_C(0, 0, 6);
  Eigen::Vector3d a = n_C.cross(Eigen::Vector3d::UnitY()).normalized();
  Eigen::Vector3d b = n_C.cross(a).normalized();
  std::vector<Eigen::Vector3f> corners;
  for (const auto& s : std::vector<Eigen::Vector2d>{{-30, -30}, {30, -30}, {30, 30}, {-30, 30}}) {
    corners.push_back((p0_C + s.x() * a + s.y() * b).cast<float>());
  }
  const Scene scene = quadScene(corners, cv::Mat());
  std::string why;
  auto renderer = Renderer::create(camera, scene, flatConfig(false), &why);
  ASSERT_TRUE(renderer) << why;
  const RenderedView view = renderer->render(Transform::Identity());
  ASSERT_EQ(view.depth_m.type(), CV_32FC1);
  double max_rel = 0.0;
  for (int v = 0; v < camera.height(); ++v) {
    for (int u = 0; u < camera.width(); ++u) {
      // Ray x = t * (x', y', 1): n . (x - p0) = 0 -> z = n.p0 / n.(x', y', 1).
      const Eigen::Vector3d ray((u - camera.cx()) / camera.fx(), (v - camera.cy()) / camera.fy(),
                                1.0);
      const double z = n_C.dot(p0_C) / n_C.dot(ray);
      const float d = view.depth_m.at<float>(v, u);
      ASSERT_TRUE(std::isfinite(d)) << u << ", " << v;
      max_rel = std::max(max_rel, std::fabs(d - z) / z);
    }
  }
  EXPECT_LT(max_rel, 2e-5);
}

TEST(Renderer, SkyIsNanAndWantDepthFalseSkipsIt) {
  const PinholeCamera camera = PinholeCamera::fromHorizontalFov(40, 30, M_PI / 2);
  const Scene scene = quadScene({{-1, -1, 5}, {1, -1, 5}, {1, 1, 5}, {-1, 1, 5}}, cv::Mat());
  std::string why;
  auto renderer = Renderer::create(camera, scene, flatConfig(false), &why);
  ASSERT_TRUE(renderer) << why;
  Transform T_W_C = Transform::Identity();
  T_W_C.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
  const RenderedView away = renderer->render(T_W_C);  // looks away from the quad
  EXPECT_EQ(cv::countNonZero(away.depth_m == away.depth_m), 0);
  const RenderedView no_depth = renderer->render(Transform::Identity(), false);
  EXPECT_TRUE(no_depth.depth_m.empty());
  EXPECT_GT(cv::countNonZero(no_depth.image), 0);
}

TEST(Renderer, TextureRowZeroIsAtTCoordinateZeroAndChannelsAreRgb) {
  // Texture: top half red, bottom half blue (RGB order); t = 0 is the top row.
  cv::Mat tex(64, 64, CV_8UC3, cv::Scalar(0, 0, 255));  // (R, G, B) = (0, 0, 255)
  tex.rowRange(0, 32).setTo(cv::Scalar(255, 0, 0));
  const PinholeCamera camera = PinholeCamera::fromHorizontalFov(64, 64, M_PI / 2);
  // Quad facing the identity camera; corner 0 (uv 0,0) top left in the image.
  const Scene scene = quadScene({{-1, -1, 2}, {1, -1, 2}, {1, 1, 2}, {-1, 1, 2}}, tex);
  std::string why;
  auto renderer = Renderer::create(camera, scene, flatConfig(true), &why);
  ASSERT_TRUE(renderer) << why;
  const RenderedView view = renderer->render(Transform::Identity());
  ASSERT_EQ(view.image.type(), CV_8UC3);
  const cv::Vec3b top = view.image.at<cv::Vec3b>(20, 32);
  const cv::Vec3b bottom = view.image.at<cv::Vec3b>(44, 32);
  EXPECT_GT(top[0], 240);
  EXPECT_LT(top[2], 15);
  EXPECT_GT(bottom[2], 240);
  EXPECT_LT(bottom[0], 15);
}

TEST(Renderer, NoiseIsSeededAndOffByDefault) {
  const PinholeCamera camera = PinholeCamera::fromHorizontalFov(40, 30, M_PI / 2);
  const Scene scene = quadScene({{-1, -1, 5}, {1, -1, 5}, {1, 1, 5}, {-1, 1, 5}}, cv::Mat());
  Renderer::Config config = flatConfig(false);
  std::string why;
  auto clean = Renderer::create(camera, scene, config, &why);
  ASSERT_TRUE(clean) << why;
  config.noise_stddev = 4.0;
  auto noisy_a = Renderer::create(camera, scene, config, &why);
  auto noisy_b = Renderer::create(camera, scene, config, &why);
  ASSERT_TRUE(noisy_a && noisy_b) << why;
  const cv::Mat c0 = clean->render(Transform::Identity()).image;
  const cv::Mat c1 = clean->render(Transform::Identity()).image;
  const cv::Mat a = noisy_a->render(Transform::Identity()).image;
  const cv::Mat b = noisy_b->render(Transform::Identity()).image;
  EXPECT_EQ(cv::norm(c0, c1, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0);  // same seed, same sequence
  EXPECT_GT(cv::norm(a, c0, cv::NORM_L1), 0.0);
}

TEST(Renderer, MotionBlurSmearsAnEdgeOverTheMotionAndIsOffByDefault) {
  // A white quad on black sky 5 m ahead; the camera moves 1 m sideways during the exposure,
  // so each vertical edge sweeps fx * 1 / 5 = 8 px.
  const PinholeCamera camera = PinholeCamera::fromHorizontalFov(80, 50, M_PI / 2);
  const Scene scene = quadScene({{-1, -1, 5}, {1, -1, 5}, {1, 1, 5}, {-1, 1, 5}}, cv::Mat());
  Transform open = Transform::Identity(), close = Transform::Identity();
  open.translation().x() = -0.5;
  close.translation().x() = 0.5;
  const double sweep_px = camera.fx() * 1.0 / 5.0;
  Renderer::Config config = flatConfig(false);
  std::string why;
  auto sharp = Renderer::create(camera, scene, config, &why);
  ASSERT_TRUE(sharp) << why;
  EXPECT_EQ(config.motion_blur_samples, 1);
  config.motion_blur_samples = 16;
  auto blurred = Renderer::create(camera, scene, config, &why);
  ASSERT_TRUE(blurred) << why;

  // Off by default: renderMotion is the sharp view at the middle of the exposure.
  const cv::Mat mid = sharp->render(Transform::Identity()).image;
  EXPECT_EQ(cv::norm(sharp->renderMotion(open, close).image, mid, cv::NORM_INF), 0.0);
  // No motion: blur changes nothing.
  EXPECT_EQ(cv::norm(blurred->renderMotion(Transform::Identity(), Transform::Identity()).image,
                     mid, cv::NORM_INF),
            0.0);

  const RenderedView view = blurred->renderMotion(open, close);
  const int row = 25;
  auto grey = [&](const cv::Mat& img) {
    int n = 0;
    for (int u = 0; u < img.cols; ++u) {
      const int value = img.at<uchar>(row, u);
      n += value > 8 && value < 247;
    }
    return n;
  };
  EXPECT_EQ(grey(mid), 0);
  // Two edges, each smeared over about the sweep.
  EXPECT_NEAR(grey(view.image), 2.0 * sweep_px, 4.0);
  // The edges' centres stay where the middle pose sees them: half grey there.
  const double u_left = camera.project(Eigen::Vector3d(-1, 0, 5)).x();
  const double u_right = camera.project(Eigen::Vector3d(1, 0, 5)).x();
  EXPECT_NEAR(view.image.at<uchar>(row, static_cast<int>(u_left)), 128, 24);
  EXPECT_NEAR(view.image.at<uchar>(row, static_cast<int>(u_right)), 128, 24);
  // Light is conserved: the quad's total brightness is the same, blurred or not.
  EXPECT_NEAR(cv::sum(view.image.row(row))[0], cv::sum(mid.row(row))[0], 255.0 * 1.5);
  // The depth is that of the middle pose.
  ASSERT_FALSE(view.depth_m.empty());
  EXPECT_NEAR(view.depth_m.at<float>(row, 40), 5.0, 1e-3);
}

TEST(StereoRenderer, MotionBlurMovesTheCamerasRigidlyWithTheBody) {
  const PinholeCamera camera = PinholeCamera::fromHorizontalFov(80, 50, M_PI / 2);
  const auto rig = StereoRigConfig::forwardStereo(camera, 0.11, 5.0 * M_PI / 180.0);
  const Scene scene = quadScene({{5, 1, -1}, {5, -1, -1}, {5, -1, 1}, {5, 1, 1}}, cv::Mat());
  Renderer::Config config = flatConfig(false);
  config.motion_blur_samples = 8;
  std::string why;
  auto stereo = StereoRenderer::create(rig, scene, config, &why);
  ASSERT_TRUE(stereo) << why;
  Transform open = Transform::Identity(), close = Transform::Identity();
  open.linear() = Eigen::AngleAxisd(-0.05, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  close.linear() = Eigen::AngleAxisd(0.05, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const StereoFrame blurred = stereo->renderMotion(open, close);
  const StereoFrame still = stereo->render(Transform::Identity());
  // The frame's poses are those of the middle of the exposure ...
  EXPECT_TRUE(blurred.T_W_CL.isApprox(still.T_W_CL, 1e-12));
  EXPECT_TRUE(blurred.T_W_CR.isApprox(still.T_W_CR, 1e-12));
  EXPECT_LT(cv::norm(blurred.depth_left_m, still.depth_left_m, cv::NORM_INF), 1e-4);
  // ... and a yaw sweep blurs both images.
  EXPECT_GT(cv::norm(blurred.left, still.left, cv::NORM_L1), 255.0 * 4);
  EXPECT_GT(cv::norm(blurred.right, still.right, cv::NORM_L1), 255.0 * 4);
}

TEST(Renderer, RejectsBadConfigAndCamera) {
  const Scene scene = quadScene({{-1, -1, 5}, {1, -1, 5}, {1, 1, 5}, {-1, 1, 5}}, cv::Mat());
  std::string why;
  Renderer::Config config;
  config.near_m = 0.0;
  EXPECT_FALSE(
      Renderer::create(PinholeCamera::fromHorizontalFov(40, 30, 1.0), scene, config, &why));
  EXPECT_NE(why.find("near_m"), std::string::npos) << why;
  EXPECT_FALSE(Renderer::create(PinholeCamera(), scene, Renderer::Config(), &why));
  EXPECT_NE(why.find("camera"), std::string::npos) << why;
}

TEST(StereoRenderer, RightCameraSitsOneBaselineAlongLeftXAndSeesTheDisparity) {
  const PinholeCamera camera = PinholeCamera::fromHorizontalFov(160, 100, M_PI / 2);
  const auto rig = StereoRigConfig::forwardStereo(camera, 0.11, 5.0 * M_PI / 180.0);
  EXPECT_NEAR(rig.baseline(), 0.11, 1e-12);
  const Transform T_CL_CR = rig.T_B_CL.inverse() * rig.T_B_CR;
  EXPECT_NEAR(T_CL_CR.translation().x(), 0.11, 1e-12);
  EXPECT_NEAR(T_CL_CR.translation().tail<2>().norm(), 0.0, 1e-12);
  EXPECT_TRUE(T_CL_CR.linear().isIdentity(1e-9));

  // A textured wall 3 m in front of the body: the disparity is fx * b / z.
  cv::Mat tex(256, 256, CV_8UC3);
  cv::randu(tex, 0, 255);
  cv::GaussianBlur(tex, tex, cv::Size(5, 5), 1.5);
  const Scene scene = quadScene({{3, 4, -4}, {3, -4, -4}, {3, -4, 4}, {3, 4, 4}}, tex);
  std::string why;
  auto stereo = StereoRenderer::create(rig, scene, flatConfig(false), &why);
  ASSERT_TRUE(stereo) << why;
  const StereoFrame f = stereo->render(Transform::Identity());
  ASSERT_FALSE(f.left.empty());
  ASSERT_FALSE(f.right.empty());
  ASSERT_FALSE(f.depth_left_m.empty());
  const float z = f.depth_left_m.at<float>(50, 80);
  ASSERT_TRUE(std::isfinite(z));
  const double expected_disparity = camera.fx() * 0.11 / z;
  // Find the disparity of a central patch by SSD search along the row.
  const cv::Rect patch(70, 40, 21, 21);
  double best = 1e18;
  int best_d = -1;
  for (int d = 0; d < 30; ++d) {
    const double ssd = cv::norm(f.left(patch), f.right(patch - cv::Point(d, 0)), cv::NORM_L2SQR);
    if (ssd < best) {
      best = ssd;
      best_d = d;
    }
  }
  EXPECT_NEAR(best_d, expected_disparity, 1.0);
}

TEST(ProceduralScenes, ChurchYamlIsRichlyAndCapitolYamlWeaklyTextured) {
  // Median gradient of the facade pixels seen from 12 m: the church must have much more
  // fine texture than the capitol (the paper's two scenarios).
  const PinholeCamera camera = PinholeCamera::fromHorizontalFov(188, 120, M_PI / 2);
  auto facadeGradient = [&](const std::string& type, const Eigen::Vector3d& p_W) {
    Scene scene;
    std::string why;
    EXPECT_TRUE(loadScene(std::string(AMVS_SCENES_DIR) + "/" + type + ".yaml", &scene, &why))
        << why;
    auto renderer = Renderer::create(camera, scene, Renderer::Config(), &why);
    EXPECT_TRUE(renderer) << why;
    if (!renderer) return 0.0;
    Transform T_W_C = Transform::Identity();
    T_W_C.linear() = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix() *
                     common::R_body_optical(0.0);  // looking north
    T_W_C.translation() = p_W;
    const RenderedView view = renderer->render(T_W_C);
    cv::Mat gx, gy, mag;
    cv::Sobel(view.image, gx, CV_32F, 1, 0);
    cv::Sobel(view.image, gy, CV_32F, 0, 1);
    cv::magnitude(gx, gy, mag);
    // Only pixels on the structure (depth well short of the ground behind it).
    std::vector<float> values;
    for (int v = 1; v < mag.rows - 1; ++v) {
      for (int u = 1; u < mag.cols - 1; ++u) {
        const float d = view.depth_m.at<float>(v, u);
        const Eigen::Vector3d p = T_W_C * camera.unproject(Eigen::Vector2d(u, v), d);
        if (std::isfinite(d) && p.z() > 1.0) values.push_back(mag.at<float>(v, u));
      }
    }
    EXPECT_GT(values.size(), mag.total() / 4) << type;
    if (values.empty()) return 0.0;
    std::nth_element(values.begin(), values.begin() + values.size() / 2, values.end());
    return static_cast<double>(values[values.size() / 2]);
  };
  const double church = facadeGradient("church", {8, -26, 6});
  const double capitol = facadeGradient("capitol", {-16, -24, 6});
  EXPECT_GT(church, 4.0 * capitol) << "church " << church << ", capitol " << capitol;
  EXPECT_GT(church, 20.0);
}

}  // namespace
}  // namespace sim
}  // namespace active_mvs
