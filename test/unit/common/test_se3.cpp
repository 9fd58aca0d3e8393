#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "active_mvs/common/se3.h"

namespace c = active_mvs::common;

TEST(Se3, MakeTransformNormalisesAndRejectsBadInput) {
  c::Transform T;
  ASSERT_TRUE(c::makeTransform(Eigen::Vector3d(1, 2, 3), Eigen::Quaterniond(2, 0, 0, 0), &T));
  EXPECT_TRUE(T.linear().isApprox(Eigen::Matrix3d::Identity()));
  EXPECT_TRUE(c::isValidTransform(T));
  EXPECT_FALSE(c::makeTransform(Eigen::Vector3d(NAN, 0, 0), Eigen::Quaterniond::Identity(), &T));
  EXPECT_FALSE(c::makeTransform(Eigen::Vector3d::Zero(), Eigen::Quaterniond(0, 0, 0, 0), &T));
  EXPECT_FALSE(
      c::makeTransform(Eigen::Vector3d::Zero(), Eigen::Quaterniond(INFINITY, 0, 0, 0), &T));
  c::Transform bad = c::Transform::Identity();
  bad.linear()(0, 0) = 2.0;
  EXPECT_FALSE(c::isValidTransform(bad));
}

TEST(Se3, ExpLogRoundTrip) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-2.0, 2.0);
  for (int i = 0; i < 200; ++i) {
    Eigen::Vector3d w(u(rng), u(rng), u(rng));
    if (w.norm() > 3.0) w *= 3.0 / w.norm();
    const Eigen::Matrix3d R = c::expSO3(w);
    EXPECT_NEAR(R.determinant(), 1.0, 1e-12);
    EXPECT_NEAR((c::logSO3(R) - w).norm(), 0.0, 1e-9);
    EXPECT_NEAR(c::rotationAngle(Eigen::Matrix3d::Identity(), R), w.norm(), 1e-9);
  }
  EXPECT_TRUE((c::skew(Eigen::Vector3d(1, 2, 3)) * Eigen::Vector3d(4, 5, 6))
                  .isApprox(Eigen::Vector3d(1, 2, 3).cross(Eigen::Vector3d(4, 5, 6))));
}

TEST(Se3, RelativeTransformAndInterpolation) {
  c::Transform T_W_A = c::Transform::Identity();
  T_W_A.linear() = c::expSO3(Eigen::Vector3d(0.1, 0.2, 0.3));
  T_W_A.translation() = Eigen::Vector3d(1, 0, 0);
  c::Transform T_W_B = c::Transform::Identity();
  T_W_B.linear() = c::expSO3(Eigen::Vector3d(-0.3, 0.0, 0.5));
  T_W_B.translation() = Eigen::Vector3d(0, 2, 1);
  const c::Transform T_A_B = c::relativeTransform(T_W_A, T_W_B);
  EXPECT_TRUE((T_W_A * T_A_B).matrix().isApprox(T_W_B.matrix(), 1e-12));
  EXPECT_TRUE(c::interpolate(T_W_A, T_W_B, 0.0).matrix().isApprox(T_W_A.matrix(), 1e-12));
  EXPECT_TRUE(c::interpolate(T_W_A, T_W_B, 1.0).matrix().isApprox(T_W_B.matrix(), 1e-12));
  const c::Transform mid = c::interpolate(T_W_A, T_W_B, 0.5);
  EXPECT_NEAR(c::rotationAngle(T_W_A.linear(), mid.linear()),
              c::rotationAngle(mid.linear(), T_W_B.linear()), 1e-9);
  EXPECT_TRUE(mid.translation().isApprox(Eigen::Vector3d(0.5, 1.0, 0.5)));
}

TEST(Se3, ForwardCameraLooksAlongBodyX) {
  const Eigen::Matrix3d R0 = c::R_body_optical(0.0);
  EXPECT_NEAR(R0.determinant(), 1.0, 1e-12);
  // Optical z (forward) is body x; optical y (down) is body -z; optical x (right) is -y.
  EXPECT_TRUE((R0 * Eigen::Vector3d::UnitZ()).isApprox(Eigen::Vector3d::UnitX()));
  EXPECT_TRUE((R0 * Eigen::Vector3d::UnitY()).isApprox(-Eigen::Vector3d::UnitZ()));
  EXPECT_TRUE((R0 * Eigen::Vector3d::UnitX()).isApprox(-Eigen::Vector3d::UnitY()));
  // Pitched 5 degrees down: the optical axis points below the horizon.
  const Eigen::Vector3d z = c::R_body_optical(5.0 * M_PI / 180.0) * Eigen::Vector3d::UnitZ();
  EXPECT_NEAR(std::asin(-z.z()) * 180.0 / M_PI, 5.0, 1e-9);
  EXPECT_GT(z.x(), 0.99);
}
