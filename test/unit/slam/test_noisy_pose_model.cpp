#include <cmath>

#include <gtest/gtest.h>

#include "active_mvs/slam/noisy_pose_model.h"

namespace s = active_mvs::slam;
namespace c = active_mvs::common;

namespace {
c::Transform along(double x) {
  c::Transform T = c::Transform::Identity();
  T.translation() = Eigen::Vector3d(x, 0, 2);
  return T;
}
}  // namespace

TEST(NoisyPoseModel, ZeroNoiseIsTheTruth) {
  s::NoisyPoseModel::Config cfg;
  cfg.drift_m_per_sqrt_m = cfg.yaw_drift_rad_per_sqrt_m = cfg.noise_m = cfg.noise_rad = 0.0;
  s::NoisyPoseModel m(cfg);
  for (int i = 0; i < 50; ++i) EXPECT_TRUE(m.apply(along(0.1 * i)).isApprox(along(0.1 * i)));
}

TEST(NoisyPoseModel, DriftGrowsWithDistanceAndIsSeeded) {
  s::NoisyPoseModel::Config cfg;
  cfg.noise_m = cfg.noise_rad = 0.0;
  cfg.drift_m_per_sqrt_m = 0.01;
  cfg.yaw_drift_rad_per_sqrt_m = 0.0;  // the position walk alone (yaw adds a lever arm)
  // Mean squared drift after L metres: 3 axes * (0.01)^2 * L, averaged over seeds.
  double sum_sq = 0.0;
  const int seeds = 200;
  for (int seed = 1; seed <= seeds; ++seed) {
    cfg.seed = seed;
    s::NoisyPoseModel m(cfg);
    c::Transform T;
    for (int i = 0; i <= 1000; ++i) T = m.apply(along(0.1 * i));  // 100 m
    sum_sq += (T.translation() - along(100.0).translation()).squaredNorm();
  }
  EXPECT_NEAR(sum_sq / seeds, 3 * 1e-4 * 100.0, 0.35 * 3e-2);
  cfg.seed = 5;
  s::NoisyPoseModel a(cfg), b(cfg);
  for (int i = 0; i < 20; ++i) EXPECT_TRUE(a.apply(along(i)).isApprox(b.apply(along(i))));
  // Standing still: no drift.
  s::NoisyPoseModel still(cfg);
  for (int i = 0; i < 20; ++i) EXPECT_TRUE(still.apply(along(1.0)).isApprox(along(1.0)));
}

TEST(NoisyPoseModel, RejectsNegativeParameters) {
  s::NoisyPoseModel::Config cfg;
  cfg.noise_m = -1.0;
  std::string why;
  EXPECT_FALSE(cfg.isValid(&why));
  EXPECT_NE(why.find("noise_m"), std::string::npos);
}
