#include <algorithm>
#include <cmath>

#include <gtest/gtest.h>

#include "active_mvs/depth/depth_estimator.h"
#include "active_mvs/depth/synthetic_views.h"

namespace c = active_mvs::common;
namespace d = active_mvs::depth;

namespace {

const c::PinholeCamera kCam = c::PinholeCamera::fromHorizontalFov(96, 60, M_PI / 2);

cv::Mat noise(int seed) {
  cv::Mat m(kCam.height(), kCam.width(), CV_8U);
  cv::RNG rng(seed);
  rng.fill(m, cv::RNG::UNIFORM, 0, 255);
  return m;
}

// Keyframe i on a line along x, looking at +y.
d::KeyframeData keyframe(std::uint32_t id, double x) {
  d::KeyframeData k;
  k.id = id;
  k.camera = kCam;
  k.T_W_C = d::lookAt(Eigen::Vector3d(x, 0, 0), Eigen::Vector3d(x, 10, 0));
  k.gray = noise(static_cast<int>(id) + 1);
  if (id > 0) {
    k.covisible_ids = {id - 1};
    k.covisible_weights = {50};
  }
  return k;
}

d::DepthEstimator::Config smallConfig() {
  d::DepthEstimator::Config cfg;
  cfg.num_sources = 3;
  cfg.wait_keyframes = 2;
  cfg.max_pending = 3;
  cfg.min_depth_m = 2.0;
  cfg.max_depth_m = 30.0;
  return cfg;
}

}  // namespace

TEST(DepthEstimator, RejectsBadKeyframes) {
  d::DepthEstimator est(smallConfig());
  std::string why;
  d::KeyframeData k = keyframe(0, 0.0);
  k.gray = cv::Mat(10, 10, CV_8U, cv::Scalar(3));
  EXPECT_FALSE(est.addKeyframe(k, &why));
  EXPECT_NE(why.find("differs from camera_info"), std::string::npos) << why;
  k = keyframe(0, 0.0);
  k.gray.setTo(0);
  EXPECT_FALSE(est.addKeyframe(k, &why));
  EXPECT_NE(why.find("blank"), std::string::npos) << why;
  k = keyframe(0, 0.0);
  k.T_W_C.translation().x() = std::nan("");
  EXPECT_FALSE(est.addKeyframe(k, &why));
  EXPECT_TRUE(est.addKeyframe(keyframe(0, 0.0), &why)) << why;
  EXPECT_FALSE(est.addKeyframe(keyframe(0, 0.0), &why));  // duplicate
  EXPECT_EQ(est.counters().bad_keyframes, 4u);
  EXPECT_EQ(est.keyframeCount(), 1u);
}

TEST(DepthEstimator, WaitsThenProcessesAndBoundsPending) {
  d::DepthEstimator est(smallConfig());
  std::string why;
  ASSERT_TRUE(est.addKeyframe(keyframe(0, 0.0), &why));
  EXPECT_TRUE(est.processReady().empty());
  ASSERT_TRUE(est.addKeyframe(keyframe(1, 1.0), &why));
  EXPECT_TRUE(est.processReady().empty());
  ASSERT_TRUE(est.addKeyframe(keyframe(2, 2.0), &why));
  const auto out = est.processReady();  // keyframe 0 has 2 followers now
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].keyframe_id, 0u);
  EXPECT_EQ(out[0].source_ids, std::vector<std::uint32_t>({1}));  // covisible neighbour
  EXPECT_EQ(out[0].depth.depth_m.size(), cv::Size(kCam.width(), kCam.height()));
  EXPECT_EQ(est.pendingCount(), 2u);
  EXPECT_EQ(est.flush().size(), 2u);
  EXPECT_EQ(est.pendingCount(), 0u);
}

namespace {

std::vector<std::uint32_t> ids(const std::vector<d::DepthResult>& results) {
  std::vector<std::uint32_t> out;
  for (const auto& r : results) out.push_back(r.keyframe_id);
  return out;
}

}  // namespace

TEST(DepthEstimator, TooManyPendingProcessesTheOldestEarlyAndCountsIt) {
  d::DepthEstimator::Config cfg = smallConfig();
  cfg.wait_keyframes = 5;
  cfg.max_pending = 2;
  d::DepthEstimator est(cfg);
  std::string why;
  for (std::uint32_t i = 0; i < 4; ++i) ASSERT_TRUE(est.addKeyframe(keyframe(i, i), &why));
  // Four pending, at most two may wait: 0 and 1 go now, before 5 keyframes followed them.
  EXPECT_EQ(ids(est.processReady()), std::vector<std::uint32_t>({0, 1}));
  EXPECT_EQ(est.counters().dropped_references, 2u);
  EXPECT_EQ(est.pendingCount(), 2u);
  EXPECT_TRUE(est.processReady().empty());  // two pending: within the bound
  ASSERT_TRUE(est.addKeyframe(keyframe(4, 4.0), &why));
  EXPECT_EQ(ids(est.processReady()), std::vector<std::uint32_t>({2}));
  EXPECT_EQ(est.counters().dropped_references, 3u);
  EXPECT_EQ(est.counters().processed_references, 3u);
  // flush() is the end of a flight, not an early finalisation: not counted.
  EXPECT_EQ(ids(est.flush()), std::vector<std::uint32_t>({3, 4}));
  EXPECT_EQ(est.counters().dropped_references, 3u);
  EXPECT_EQ(est.counters().processed_references, 5u);
}

TEST(DepthEstimator, TooManyPendingDoesNotCountReferencesThatHadWaited) {
  d::DepthEstimator est(smallConfig());  // wait 2, at most 3 pending
  std::string why;
  for (std::uint32_t i = 0; i < 4; ++i) ASSERT_TRUE(est.addKeyframe(keyframe(i, i), &why));
  // 0 and 1 have 3 and 2 followers: ready anyway, so none of them is dropped early.
  EXPECT_EQ(ids(est.processReady()), std::vector<std::uint32_t>({0, 1}));
  EXPECT_EQ(est.counters().dropped_references, 0u);
  EXPECT_EQ(est.pendingCount(), 2u);
}

TEST(DepthEstimator, MaxKeyframesDropsTheOldestProcessedKeyframesOnly) {
  d::DepthEstimator::Config cfg = smallConfig();
  cfg.max_keyframes = 2;
  d::DepthEstimator est(cfg);
  std::string why;
  for (std::uint32_t i = 0; i < 3; ++i) ASSERT_TRUE(est.addKeyframe(keyframe(i, i), &why));
  // Three held over a bound of two: all are pending references, none may go.
  EXPECT_EQ(est.keyframeCount(), 3u);
  EXPECT_EQ(ids(est.processReady()), std::vector<std::uint32_t>({0}));
  // 0 is processed: it is the oldest one not pending, and goes.
  EXPECT_EQ(est.keyframeCount(), 2u);
  EXPECT_FALSE(est.hasKeyframe(0));
  EXPECT_TRUE(est.hasKeyframe(1));
  EXPECT_TRUE(est.hasKeyframe(2));
  ASSERT_TRUE(est.addKeyframe(keyframe(3, 3.0), &why));
  EXPECT_EQ(est.keyframeCount(), 3u);
  const auto out = est.processReady();
  ASSERT_EQ(ids(out), std::vector<std::uint32_t>({1}));
  // Its covisible neighbour 0 was dropped: only 2 (which names 1) is left as a source.
  EXPECT_EQ(out[0].source_ids, std::vector<std::uint32_t>({2}));
  EXPECT_EQ(est.keyframeCount(), 2u);
  EXPECT_FALSE(est.hasKeyframe(1));
  EXPECT_TRUE(est.hasKeyframe(2));
  EXPECT_TRUE(est.hasKeyframe(3));
  EXPECT_EQ(est.counters().dropped_references, 0u);
}

TEST(DepthEstimator, MaxKeyframesDropsTheOldestOfSeveralProcessedKeyframes) {
  // In the test above only one keyframe is ever free to go; here two are, and only the
  // older one may.
  d::DepthEstimator::Config cfg = smallConfig();  // wait 2
  cfg.max_keyframes = 3;
  cfg.max_pending = 10;  // out of the way
  d::DepthEstimator est(cfg);
  std::string why;
  for (std::uint32_t i = 0; i < 4; ++i) ASSERT_TRUE(est.addKeyframe(keyframe(i, i), &why));
  EXPECT_EQ(est.keyframeCount(), 4u);  // all pending: none may go yet
  // 0 and 1 have 3 and 2 followers: processed. Four held over a bound of three, 0 and 1
  // free to go: the older one, 0, goes.
  EXPECT_EQ(ids(est.processReady()), std::vector<std::uint32_t>({0, 1}));
  EXPECT_EQ(est.keyframeCount(), 3u);
  EXPECT_FALSE(est.hasKeyframe(0));
  EXPECT_TRUE(est.hasKeyframe(1));
  EXPECT_TRUE(est.hasKeyframe(2));
  EXPECT_TRUE(est.hasKeyframe(3));
  // 1 is still a source: 2 names it, 3 names 2.
  const auto out = est.flush();
  ASSERT_EQ(ids(out), std::vector<std::uint32_t>({2, 3}));
  std::vector<std::uint32_t> sources = out[0].source_ids;
  std::sort(sources.begin(), sources.end());
  EXPECT_EQ(sources, std::vector<std::uint32_t>({1, 3}));
  EXPECT_EQ(est.counters().dropped_references, 0u);
  EXPECT_EQ(est.counters().processed_references, 4u);
}

TEST(DepthEstimator, ZeroBaselineSourcesAreRejected) {
  d::DepthEstimator est(smallConfig());
  std::string why;
  ASSERT_TRUE(est.addKeyframe(keyframe(0, 0.0), &why));
  ASSERT_TRUE(est.addKeyframe(keyframe(1, 0.0), &why));  // same place
  bool used_target = true;
  EXPECT_TRUE(est.selectSources(0, &used_target).empty());
  EXPECT_FALSE(used_target);
  EXPECT_EQ(est.counters().rejected_sources, 1u);
}

TEST(DepthEstimator, ViewTargetRanksSourcesByFsrc) {
  d::DepthEstimator est(smallConfig());
  std::string why;
  // Reference at x = 0; candidates along x. For a target 10 m ahead the 15 degree parallax
  // is at x = 10 tan(15 deg) = 2.68 m.
  ASSERT_TRUE(est.addKeyframe(keyframe(0, 0.0), &why));
  const double xs[] = {0.5, 1.0, 2.0, 2.7, 3.5, 6.0};
  for (int i = 0; i < 6; ++i) {
    d::KeyframeData k = keyframe(10 + i, xs[i]);
    k.T_W_C = d::lookAt(Eigen::Vector3d(xs[i], 0, 0), Eigen::Vector3d(0, 10, 0));
    k.covisible_ids.clear();
    k.covisible_weights.clear();
    ASSERT_TRUE(est.addKeyframe(k, &why));
  }
  d::ViewTargetData t;
  t.T_W_ref = keyframe(0, 0.0).T_W_C;
  t.target_W = Eigen::Vector3d(0, 10, 0);
  est.setViewTargets({t});
  bool used_target = false;
  const auto src = est.selectSources(0, &used_target);
  EXPECT_TRUE(used_target);
  ASSERT_EQ(src.size(), 3u);
  EXPECT_EQ(src[0], 13u);  // x = 2.7: parallax closest to 15 degrees
}

TEST(DepthEstimator, PoseUpdatesReanchorPendingReferences) {
  d::DepthEstimator est(smallConfig());
  std::string why;
  ASSERT_TRUE(est.addKeyframe(keyframe(0, 0.0), &why));
  ASSERT_TRUE(est.addKeyframe(keyframe(1, 1.0), &why));
  const c::Transform moved = keyframe(0, 0.5).T_W_C;
  EXPECT_EQ(est.updatePoses({0, 99}, {moved, moved}), 1);
  EXPECT_EQ(est.counters().unknown_pose_updates, 1u);
  const auto out = est.flush();
  ASSERT_EQ(out.size(), 2u);
  EXPECT_LT((out[0].T_W_C.translation() - moved.translation()).norm(), 1e-12);
}

TEST(DepthEstimator, FilterTakesTheSourcesByIncreasingBaseline) {
  // Given widest first, the filter still runs the nearest source first (its epipolar segment
  // over the whole prior is the shortest); off, it keeps the given order.
  for (const bool near_first : {true, false}) {
    d::DepthEstimator::Config cfg = smallConfig();
    cfg.sources_near_first = near_first;
    d::DepthEstimator est(cfg);
    std::string why;
    for (std::uint32_t i = 0; i < 4; ++i) ASSERT_TRUE(est.addKeyframe(keyframe(i, 0.3 * i), &why));
    const d::DepthResult r = est.processReference(0, {3, 1, 2});
    const std::vector<std::uint32_t> expected =
        near_first ? std::vector<std::uint32_t>{1, 2, 3} : std::vector<std::uint32_t>{3, 1, 2};
    EXPECT_EQ(r.source_ids, expected) << "near_first " << near_first;
  }
}

TEST(DepthEstimator, WithoutTargetRanksSourcesByFsrcOverTheScenePointsItSees) {
  // Keyframes along x looking at +y; a textured plane at y = 10 seen by an earlier
  // reference gives the scene points. f_src (15 degree parallax at 10 m) prefers a source
  // 2.7 m away over the covisible neighbour 0.3 m away; without points (memory 0) the
  // covisibility decides.
  for (const int memory : {30, 0}) {
    d::DepthEstimator::Config cfg = smallConfig();
    cfg.num_sources = 1;
    cfg.wait_keyframes = 0;
    cfg.scene_memory_refs = memory;
    cfg.scene_sample_px = 4;
    d::DepthEstimator est(cfg);
    std::string why;
    d::DepthResult seen;
    seen.T_W_C = keyframe(0, 0.0).T_W_C;
    seen.camera = kCam;
    seen.depth.depth_m = cv::Mat(kCam.height(), kCam.width(), CV_32F, cv::Scalar(10.f));
    est.rememberScenePointsForTest(seen);
    d::KeyframeData ref = keyframe(10, 0.0);
    ref.covisible_ids = {11};
    ref.covisible_weights = {100};
    ASSERT_TRUE(est.addKeyframe(ref, &why));
    d::KeyframeData near = keyframe(11, 0.3), far = keyframe(12, 2.7);
    near.covisible_ids = {10};
    far.covisible_ids.clear();
    far.covisible_weights.clear();
    ASSERT_TRUE(est.addKeyframe(near, &why));
    ASSERT_TRUE(est.addKeyframe(far, &why));
    bool used_target = true;
    const auto sources = est.selectSources(10, &used_target);
    EXPECT_FALSE(used_target);
    ASSERT_EQ(sources.size(), 1u);
    EXPECT_EQ(sources[0], memory > 0 ? 12u : 11u) << "memory " << memory;
  }
}
