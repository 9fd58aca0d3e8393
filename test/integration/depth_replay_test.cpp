// rostest of depth_node on recorded keyframes: plays the keyframes of
// test/integration/data/depth_replay_small.bag (the simulator's small scene, slam_node in
// ground-truth mode; recorded by data/record_depth_replay_bag.sh) one by one, waiting for
// each acknowledgement, and checks every depth map against the scene's true depth rendered
// for the map's own pose and camera_info.
#include <cmath>
#include <map>
#include <string>
#include <vector>

#include <cv_bridge/cv_bridge.h>
#include <gtest/gtest.h>
#include <ros/ros.h>
#include <rosbag/bag.h>
#include <rosbag/view.h>

#include "active_mvs/DepthMap.h"
#include "active_mvs/Keyframe.h"
#include "active_mvs/ros/conversions.h"
#include "active_mvs/sim/renderer.h"
#include "active_mvs/sim/scene.h"
#include "depth_feeder.h"

namespace {

struct Errors {
  int structure = 0;  ///< pixels whose true depth is finite and within the depth range
  int filled = 0;
  int converged = 0;
  int within_2pct = 0;
  std::vector<double> rel_errors;
};

}  // namespace

TEST(DepthReplay, RecordedKeyframesGiveDepthMapsThatMatchTheScene) {
  ros::NodeHandle nh, pnh("~");
  std::string bag_path, scene_path;
  ASSERT_TRUE(pnh.getParam("bag", bag_path)) << "~bag is required";
  ASSERT_TRUE(pnh.getParam("scene", scene_path)) << "~scene is required";

  std::vector<active_mvs::KeyframeConstPtr> keyframes;
  {
    rosbag::Bag bag(bag_path, rosbag::bagmode::Read);
    rosbag::View view(bag, rosbag::TopicQuery(std::vector<std::string>{"slam/keyframe"}));
    for (const rosbag::MessageInstance& m : view) {
      active_mvs::KeyframeConstPtr kf = m.instantiate<active_mvs::Keyframe>();
      if (kf) keyframes.push_back(kf);
    }
  }
  ASSERT_GE(keyframes.size(), 12u) << bag_path;

  active_mvs::test::DepthFeeder feeder(nh);
  ASSERT_TRUE(feeder.waitForConnections()) << "depth_node is not connected";
  for (const active_mvs::KeyframeConstPtr& kf : keyframes) {
    ASSERT_TRUE(feeder.sendAndWait(*kf)) << "no ack for keyframe " << kf->id;
    EXPECT_EQ(feeder.lastAck(), kf->id);
  }
  // With wait_keyframes = 5 every keyframe but the last five is processed.
  const std::size_t expected = keyframes.size() - 5;
  feeder.waitForMaps(expected);
  const auto& maps = feeder.maps();
  ASSERT_EQ(maps.size(), expected);

  active_mvs::sim::Scene scene;
  std::string why;
  ASSERT_TRUE(active_mvs::sim::loadScene(scene_path, &scene, &why)) << why;
  Errors all;
  for (const auto& [id, m] : maps) {
    active_mvs::common::PinholeCamera camera;
    active_mvs::common::Transform T_W_C;
    ASSERT_TRUE(active_mvs::ros_conv::cameraFromCameraInfo(m->camera_info, &camera, &why)) << why;
    ASSERT_TRUE(active_mvs::ros_conv::transformFromPose(m->pose, &T_W_C, &why)) << why;
    auto renderer =
        active_mvs::sim::Renderer::create(camera, scene, active_mvs::sim::Renderer::Config(), &why);
    ASSERT_TRUE(renderer) << why;
    const active_mvs::sim::RenderedView truth_view = renderer->render(T_W_C);
    const cv::Mat& truth = truth_view.depth_m;
    // The recorded image is the scene rendered at the recorded pose.
    const cv::Mat image = cv_bridge::toCvCopy(m->image)->image;
    EXPECT_LT(cv::norm(image, truth_view.image, cv::NORM_L1) / image.total(), 0.5)
        << "keyframe " << id << ": the bag does not match scenes/small.yaml";
    const cv::Mat depth = cv_bridge::toCvCopy(m->depth)->image;
    const cv::Mat flags = cv_bridge::toCvCopy(m->flags)->image;
    ASSERT_EQ(depth.size(), truth.size());
    Errors e;
    for (int y = 0; y < depth.rows; ++y) {
      for (int x = 0; x < depth.cols; ++x) {
        const float t = truth.at<float>(y, x);
        if (!std::isfinite(t) || t > 15.f) continue;  // sky, far ground
        ++e.structure;
        const float d = depth.at<float>(y, x);
        if (!std::isfinite(d)) continue;
        ++e.filled;
        e.converged += (flags.at<uchar>(y, x) & active_mvs::DepthMap::FLAG_CONVERGED) != 0;
        const double rel = std::abs(d - t) / t;
        e.within_2pct += rel < 0.02;
        e.rel_errors.push_back(rel);
      }
    }
    ASSERT_GT(e.structure, 0);
    ROS_INFO("keyframe %u: %d sources, converged %.1f %%, filled %.1f %%, within 2 %% %.1f %%", id,
             static_cast<int>(m->source_ids.size()), 100.0 * e.converged / e.structure,
             100.0 * e.filled / e.structure, 100.0 * e.within_2pct / std::max(1, e.filled));
    EXPECT_FALSE(m->source_ids.empty()) << "keyframe " << id;
    EXPECT_GT(e.filled, 0.55 * e.structure) << "keyframe " << id;
    all.structure += e.structure;
    all.filled += e.filled;
    all.converged += e.converged;
    all.within_2pct += e.within_2pct;
    all.rel_errors.insert(all.rel_errors.end(), e.rel_errors.begin(), e.rel_errors.end());
  }
  ASSERT_FALSE(all.rel_errors.empty());
  std::nth_element(all.rel_errors.begin(), all.rel_errors.begin() + all.rel_errors.size() / 2,
                   all.rel_errors.end());
  const double median = all.rel_errors[all.rel_errors.size() / 2];
  const double converged_pct = 100.0 * all.converged / all.structure;
  const double filled_pct = 100.0 * all.filled / all.structure;
  const double within_pct = 100.0 * all.within_2pct / all.filled;
  ROS_INFO("all maps: converged %.1f %%, filled %.1f %%, within 2 %% %.1f %%, median %.3f %%",
           converged_pct, filled_pct, within_pct, 100.0 * median);
  RecordProperty("converged_pct", std::to_string(converged_pct));
  RecordProperty("filled_pct", std::to_string(filled_pct));
  RecordProperty("within_2pct_pct", std::to_string(within_pct));
  // Measured at 61 / 72 / 86 % and 0.35 % (256x160 px: fx = 128, a quarter of the
  // mission camera's resolution; the ground counts as structure here).
  EXPECT_GT(converged_pct, 50.0);
  EXPECT_GT(filled_pct, 62.0);
  EXPECT_GT(within_pct, 78.0);
  EXPECT_LT(100.0 * median, 0.6);
}

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "depth_replay_test");
  ros::NodeHandle nh;
  return RUN_ALL_TESTS();
}
