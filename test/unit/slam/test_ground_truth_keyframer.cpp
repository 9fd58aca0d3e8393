#include <cmath>
#include <limits>

#include <gtest/gtest.h>

#include "active_mvs/slam/ground_truth_keyframer.h"

namespace c = active_mvs::common;
namespace s = active_mvs::slam;

namespace {
// Optical frame looking along world +y from (x, 0, 2), image y down.
c::Transform cameraAt(double x, double yaw_rad = 0.0) {
  c::Transform T = c::Transform::Identity();
  Eigen::Matrix3d R;
  R << 1, 0, 0, 0, 0, 1, 0, -1, 0;  // columns: x_C = +x_W, y_C = -z_W, z_C = +y_W
  T.linear() = Eigen::AngleAxisd(yaw_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix() * R;
  T.translation() = Eigen::Vector3d(x, 0, 2);
  return T;
}
}  // namespace

TEST(ViewOverlap, SameViewFullOppositeNone) {
  const c::PinholeCamera cam = c::PinholeCamera::fromHorizontalFov(752, 480, M_PI / 2);
  EXPECT_DOUBLE_EQ(s::viewOverlap(cameraAt(0), cameraAt(0), cam, 10.0), 1.0);
  EXPECT_DOUBLE_EQ(s::viewOverlap(cameraAt(0), cameraAt(0, M_PI), cam, 10.0), 0.0);
  // 5 m sideways at 10 m depth: about half the 20 m wide view is shared.
  const double o = s::viewOverlap(cameraAt(0), cameraAt(5), cam, 10.0);
  EXPECT_GT(o, 0.6);
  EXPECT_LT(o, 0.9);
}

TEST(GroundTruthKeyframer, RegularIntervalAndCovisibility) {
  const c::PinholeCamera cam = c::PinholeCamera::fromHorizontalFov(752, 480, M_PI / 2);
  s::GroundTruthKeyframer::Config cfg;
  cfg.frame_interval = 3;
  s::GroundTruthKeyframer kf(cfg);
  std::vector<std::uint32_t> ids;
  s::GroundTruthKeyframer::Decision last;
  for (int i = 0; i < 30; ++i) {
    s::GroundTruthKeyframer::Decision d;
    ASSERT_TRUE(kf.addFrame(cameraAt(1.0 * i), cam, &d, nullptr));
    EXPECT_EQ(d.is_keyframe, i % 3 == 0);
    if (d.is_keyframe) {
      ids.push_back(d.id);
      last = d;
    }
  }
  ASSERT_EQ(ids.size(), 10u);
  EXPECT_EQ(ids.back(), 9u);
  // The last keyframe (x = 27 m) overlaps its recent predecessors, the nearest most.
  ASSERT_FALSE(last.covisible_ids.empty());
  EXPECT_EQ(last.covisible_ids.front(), 8u);
  for (std::size_t i = 1; i < last.covisible_weights.size(); ++i)
    EXPECT_LE(last.covisible_weights[i], last.covisible_weights[i - 1]);
  // Keyframe 0 is 27 m away: more than the 24 m wide view at 12 m depth.
  EXPECT_EQ(std::count(last.covisible_ids.begin(), last.covisible_ids.end(), 0u), 0);
}

TEST(GroundTruthKeyframer, RejectsBadPoses) {
  const c::PinholeCamera cam = c::PinholeCamera::fromHorizontalFov(752, 480, M_PI / 2);
  s::GroundTruthKeyframer kf(s::GroundTruthKeyframer::Config{});
  c::Transform bad = cameraAt(0);
  bad.translation().x() = std::numeric_limits<double>::quiet_NaN();
  s::GroundTruthKeyframer::Decision d;
  std::string why;
  EXPECT_FALSE(kf.addFrame(bad, cam, &d, &why));
  EXPECT_FALSE(why.empty());
  EXPECT_EQ(kf.framesSeen(), 0u);
  EXPECT_FALSE(kf.addFrame(cameraAt(0), c::PinholeCamera(), &d, &why));
  EXPECT_TRUE(kf.addFrame(cameraAt(0), cam, &d, &why));
  EXPECT_TRUE(d.is_keyframe);
}
