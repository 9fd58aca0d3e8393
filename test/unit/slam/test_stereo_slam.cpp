// The visual SLAM on stereo pairs rendered by the simulator (the small scene): tracking
// error, keyframe policy, bad input and recovery from a blank frame.
#include <cmath>
#include <memory>

#include <gtest/gtest.h>

#include "active_mvs/sim/renderer.h"
#include "active_mvs/sim/scene.h"
#include "active_mvs/slam/stereo_slam.h"

namespace s = active_mvs::slam;
namespace c = active_mvs::common;
namespace sim = active_mvs::sim;

namespace {

class StereoSlamTest : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string why;
    ASSERT_TRUE(sim::loadScene(std::string(AMVS_SCENES_DIR) + "/small.yaml", &scene_, &why)) << why;
    const auto cam = c::PinholeCamera::fromHorizontalFov(752, 480, M_PI / 2.0);
    rig_ = sim::StereoRigConfig::forwardStereo(cam, 0.11, 5.0 * M_PI / 180.0);
    stereo_ = sim::StereoRenderer::create(rig_, scene_, sim::Renderer::Config(), &why);
    ASSERT_TRUE(stereo_) << why;
  }
  /// Body pose k of an arc around the house (0.05 m per frame, 0.5 m/s at 10 Hz).
  c::Transform bodyPose(int k) const {
    const Eigen::Vector3d centre = scene_.target_box_W.center();
    const double r = 7.0, a = -M_PI / 2 + 0.05 * k / r;
    c::Transform T = c::Transform::Identity();
    T.translation() =
        Eigen::Vector3d(centre.x() + r * std::cos(a), centre.y() + r * std::sin(a), 2.0);
    T.linear() = Eigen::AngleAxisd(a + M_PI, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    return T;
  }
  sim::Scene scene_;
  sim::StereoRigConfig rig_;
  std::unique_ptr<sim::StereoRenderer> stereo_;
};

}  // namespace

TEST_F(StereoSlamTest, TracksAnArcWithKeyframesAtTheInterval) {
  s::StereoSlam::Config cfg;
  cfg.backend_thread = false;  // reproducible
  s::StereoSlam slam(cfg, rig_.camera, rig_.baseline());
  double worst = 0.0;
  std::vector<int> keyframe_frames;
  for (int k = 0; k < 60; ++k) {
    const sim::StereoFrame f = stereo_->render(bodyPose(k), false);
    if (k == 0) slam.setInitialPose(f.T_W_CL);
    s::StereoSlam::FrameResult r;
    std::string why;
    ASSERT_TRUE(slam.track(f.left, f.right, 0.1 * k, &r, &why)) << why;
    ASSERT_TRUE(r.ok) << "frame " << k << " state " << s::kTrackStateNames[int(r.state)];
    EXPECT_GT(r.inliers, cfg.min_inliers);
    worst = std::max(worst, (r.T_W_C.translation() - f.T_W_CL.translation()).norm());
    if (r.is_keyframe) {
      keyframe_frames.push_back(k);
      if (r.keyframe_id > 0) {
        EXPECT_FALSE(r.covisible_ids.empty()) << "keyframe " << r.keyframe_id;
        EXPECT_EQ(r.covisible_ids.front(), r.keyframe_id - 1) << "most shared: the previous";
      }
    }
  }
  EXPECT_LT(worst, 0.05) << "largest position error over 3 m";
  ASSERT_GE(keyframe_frames.size(), 6u);
  EXPECT_EQ(keyframe_frames.front(), 0);
  for (std::size_t i = 1; i < keyframe_frames.size(); ++i)
    EXPECT_LE(keyframe_frames[i] - keyframe_frames[i - 1], cfg.keyframe_interval);
  const s::StereoSlam::Stats st = slam.stats();
  EXPECT_EQ(st.frames, 60u);
  EXPECT_EQ(st.lost, 0u);
  EXPECT_GE(st.bundle_runs, keyframe_frames.size() - 1);
  s::StereoSlam::PoseUpdate u;
  EXPECT_TRUE(slam.takePoseUpdate(&u));
  EXPECT_FALSE(u.loop_closure);
  EXPECT_FALSE(u.ids.empty());
}

TEST_F(StereoSlamTest, RejectsBadInputAndRecoversFromABlankFrame) {
  s::StereoSlam::Config cfg;
  cfg.backend_thread = false;
  s::StereoSlam slam(cfg, rig_.camera, rig_.baseline());
  s::StereoSlam::FrameResult r;
  std::string why;
  const cv::Mat small(240, 376, CV_8UC1, cv::Scalar(0));
  EXPECT_FALSE(slam.track(small, small, 0.0, &r, &why));
  const cv::Mat blank(480, 752, CV_8UC1, cv::Scalar(90));
  // Blank before the start: no map yet, no pose.
  EXPECT_TRUE(slam.track(blank, blank, 0.05, &r, &why));
  EXPECT_FALSE(r.ok);
  EXPECT_EQ(r.state, s::TrackState::kNotInitialised);
  for (int k = 0; k < 25; ++k) {
    const sim::StereoFrame f = stereo_->render(bodyPose(k), false);
    if (k == 0) slam.setInitialPose(f.T_W_CL);
    const double t = 0.1 * (k + 1);
    if (k == 12) {  // a blank pair (a white wall): lost, said so, no pose
      ASSERT_TRUE(slam.track(blank, blank, t, &r, &why));
      EXPECT_FALSE(r.ok);
      EXPECT_EQ(r.state, s::TrackState::kLost);
      continue;
    }
    ASSERT_TRUE(slam.track(f.left, f.right, t, &r, &why)) << why;
    EXPECT_TRUE(r.ok) << "frame " << k;
    if (k == 13) {
      EXPECT_TRUE(r.relocalised);
    }
    EXPECT_LT((r.T_W_C.translation() - f.T_W_CL.translation()).norm(), 0.05) << "frame " << k;
    if (k == 5) {  // time going backwards, and the same stamp again
      EXPECT_FALSE(slam.track(f.left, f.right, t - 0.3, &r, &why));
      EXPECT_FALSE(slam.track(f.left, f.right, t, &r, &why));
    }
  }
  EXPECT_EQ(slam.stats().relocalisations, 1u);
}

TEST(StereoSlamConfig, NamesTheBrokenField) {
  s::StereoSlam::Config cfg;
  EXPECT_TRUE(cfg.isValid());
  cfg.weak_inliers = 5;
  std::string why;
  EXPECT_FALSE(cfg.isValid(&why));
  EXPECT_NE(why.find("weak_inliers"), std::string::npos) << why;
  cfg = s::StereoSlam::Config();
  cfg.features.levels = 0;
  EXPECT_FALSE(cfg.isValid(&why));
  EXPECT_NE(why.find("features: levels"), std::string::npos) << why;
}
