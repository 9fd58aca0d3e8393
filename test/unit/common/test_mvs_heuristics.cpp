#include <cmath>

#include <gtest/gtest.h>

#include "active_mvs/common/mvs_heuristics.h"

namespace c = active_mvs::common;

namespace {
constexpr double kDeg = M_PI / 180.0;

using c::lookAt;
}  // namespace

TEST(MvsHeuristics, ConfigValidation) {
  c::MvsHeuristics::Config cfg;
  std::string why;
  EXPECT_TRUE(cfg.isValid(&why)) << why;
  cfg.sigma_prx_rad = 0.0;
  EXPECT_FALSE(cfg.isValid(&why));
  EXPECT_NE(why.find("sigma_prx_rad"), std::string::npos);
}

TEST(MvsHeuristics, ParallaxScorePeaksAtAlpha0) {
  c::MvsHeuristics h;
  EXPECT_DOUBLE_EQ(h.parallaxScore(15.0 * kDeg), 1.0);
  // One sigma (10 degrees) away: exp(-1/2).
  EXPECT_NEAR(h.parallaxScore(25.0 * kDeg), std::exp(-0.5), 1e-12);
  EXPECT_NEAR(h.parallaxScore(5.0 * kDeg), std::exp(-0.5), 1e-12);
  EXPECT_NEAR(h.parallaxScore(0.0), std::exp(-1.125), 1e-12);
  EXPECT_LT(h.parallaxScore(40.0 * kDeg), h.parallaxScore(20.0 * kDeg));
}

TEST(MvsHeuristics, RelativeDistanceScore) {
  EXPECT_DOUBLE_EQ(c::MvsHeuristics::relativeDistanceScore(10.0, 10.0), 1.0);
  EXPECT_DOUBLE_EQ(c::MvsHeuristics::relativeDistanceScore(5.0, 10.0), 0.5);
  EXPECT_DOUBLE_EQ(c::MvsHeuristics::relativeDistanceScore(10.0, 5.0), 0.5);
  EXPECT_DOUBLE_EQ(c::MvsHeuristics::relativeDistanceScore(0.0, 5.0), 0.0);
}

TEST(MvsHeuristics, FocusScoreAndAngle) {
  c::MvsHeuristics h;
  EXPECT_DOUBLE_EQ(h.focusScore(0.0), 1.0);
  EXPECT_NEAR(h.focusScore(20.0 * kDeg), std::exp(-0.5), 1e-12);
  const c::Transform T = lookAt(Eigen::Vector3d::Zero(), Eigen::Vector3d(10, 0, 0));
  EXPECT_NEAR(c::MvsHeuristics::focusAngle(T, Eigen::Vector3d(10, 0, 0)), 0.0, 1e-12);
  EXPECT_NEAR(c::MvsHeuristics::focusAngle(T, Eigen::Vector3d(10, 10, 0)), 45.0 * kDeg, 1e-12);
}

TEST(MvsHeuristics, ParallaxAngleOfSymmetricPair) {
  const Eigen::Vector3d p(0, 0, 0);
  const double d = 10.0;
  const double half = 7.5 * kDeg;
  const Eigen::Vector3d a(d * std::sin(half), -d * std::cos(half), 0);
  const Eigen::Vector3d b(-d * std::sin(half), -d * std::cos(half), 0);
  EXPECT_NEAR(c::MvsHeuristics::parallaxAngle(p, a, b), 15.0 * kDeg, 1e-12);
}

TEST(MvsHeuristics, SourceScoreCombinesTheTerms) {
  const c::PinholeCamera cam = c::PinholeCamera::fromHorizontalFov(752, 480, M_PI / 2);
  c::MvsHeuristics h;
  const Eigen::Vector3d target(0, 0, 0);
  const double d = 10.0;
  const Eigen::Vector3d c_ref(0, -d, 0);
  const c::Transform T_ref = lookAt(c_ref, target);
  // A source 15 degrees around the target at the same distance, looking at it: score 1.
  const Eigen::Vector3d c_src(d * std::sin(15 * kDeg), -d * std::cos(15 * kDeg), 0);
  EXPECT_NEAR(h.sourceScore(lookAt(c_src, target), T_ref, cam, target), 1.0, 1e-9);
  // Same place, twice as far: f_rd = 0.5.
  EXPECT_NEAR(h.sourceScore(lookAt(2.0 * c_src, target), T_ref, cam, target),
              0.5 * h.parallaxScore(c::MvsHeuristics::parallaxAngle(target, c_ref, 2.0 * c_src)),
              1e-9);
  // Looking away: invisible, score 0.
  EXPECT_DOUBLE_EQ(h.sourceScore(lookAt(c_src, 2.0 * c_src), T_ref, cam, target), 0.0);
  // A surface facing away from the source: invisible.
  const Eigen::Vector3d n_away(1, 0, 0);
  const Eigen::Vector3d c_side(d, 0.0, 0);
  EXPECT_DOUBLE_EQ(h.sourceScore(lookAt(-c_side, target), T_ref, cam, target, &n_away), 0.0);
  // Off-centre: focus penalty.
  c::Transform T_off = lookAt(c_src, Eigen::Vector3d(3, 0, 0));
  const double beta = c::MvsHeuristics::focusAngle(T_off, target);
  EXPECT_GT(beta, 0.1);
  EXPECT_NEAR(h.sourceScore(T_off, T_ref, cam, target), h.focusScore(beta), 1e-9);
}
