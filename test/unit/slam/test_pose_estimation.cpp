#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "active_mvs/slam/pose_estimation.h"

namespace s = active_mvs::slam;
namespace c = active_mvs::common;

namespace {

const c::PinholeCamera kCamera = c::PinholeCamera::fromHorizontalFov(752, 480, M_PI / 2.0);
constexpr double kBaseline = 0.11;

c::Transform truePose() {
  c::Transform T_C_W = c::Transform::Identity();
  T_C_W.linear() = c::expSO3(Eigen::Vector3d(0.1, -0.3, 0.05));
  T_C_W.translation() = Eigen::Vector3d(0.5, -0.2, 1.0);
  return T_C_W;
}

/// n points in front of the true camera, observed with noise_px; a fraction are outliers.
std::vector<s::PointObservation> scene(int n, double noise_px, double outliers, bool stereo,
                                       unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  std::normal_distribution<double> N(0.0, noise_px);
  const c::Transform T_C_W = truePose(), T_W_C = T_C_W.inverse();
  std::vector<s::PointObservation> obs;
  for (int i = 0; i < n; ++i) {
    const double z = 4.0 + 8.0 * (0.5 + 0.5 * U(rng));
    const Eigen::Vector2d uv_true(376 + 350 * U(rng), 240 + 220 * U(rng));
    const Eigen::Vector3d p_C = kCamera.unproject(uv_true, z);
    s::PointObservation o;
    o.p_W = T_W_C * p_C;
    o.uv = uv_true + Eigen::Vector2d(N(rng), N(rng));
    if (stereo) o.u_right = o.uv.x() - kCamera.fx() * kBaseline / z + N(rng);
    if (i < outliers * n) o.uv = Eigen::Vector2d(376 + 370 * U(rng), 240 + 235 * U(rng));
    obs.push_back(o);
  }
  return obs;
}

double translationError(const c::Transform& a, const c::Transform& b) {
  return (a.inverse().translation() - b.inverse().translation()).norm();
}

}  // namespace

TEST(PnpRansac, RecoversThePoseDespiteOutliers) {
  const auto obs = scene(300, 0.5, 0.3, false, 1);
  s::PoseEstimationConfig cfg;
  const s::PoseEstimate e = s::solvePnpRansac(obs, kCamera, nullptr, cfg, 0);
  ASSERT_TRUE(e.ok);
  EXPECT_LT(translationError(e.T_C_W, truePose()), 0.03);
  EXPECT_LT(c::rotationAngle(e.T_C_W.linear(), truePose().linear()), 0.005);
  // The outliers are the first 90: few of them inliers, most of the rest.
  int bad_in = 0, good_in = 0;
  for (int i = 0; i < 300; ++i) (i < 90 ? bad_in : good_in) += e.inlier[i];
  EXPECT_LT(bad_in, 5);
  EXPECT_GT(good_in, 190);
}

TEST(PnpRansac, TooFewMatchesGiveNoPose) {
  const auto obs = scene(8, 0.5, 0.0, false, 2);
  EXPECT_FALSE(s::solvePnpRansac(obs, kCamera, nullptr, s::PoseEstimationConfig(), 0).ok);
}

TEST(RefinePose, ConvergesFromAPerturbedPoseWithStereoObservations) {
  const auto obs = scene(200, 0.5, 0.2, true, 3);
  c::Transform init = truePose();
  init.linear() = init.linear() * c::expSO3(Eigen::Vector3d(0.01, -0.01, 0.005));
  init.translation() += Eigen::Vector3d(0.05, -0.04, 0.03);
  const s::PoseEstimate e =
      s::refinePose(obs, kCamera, kBaseline, init, {}, s::PoseEstimationConfig());
  ASSERT_TRUE(e.ok);
  EXPECT_LT(translationError(e.T_C_W, truePose()), 0.01);
  EXPECT_LT(c::rotationAngle(e.T_C_W.linear(), truePose().linear()), 0.002);
  int bad_in = 0;
  for (int i = 0; i < 40; ++i) bad_in += e.inlier[i];
  EXPECT_LT(bad_in, 3) << "outliers kept";
}
