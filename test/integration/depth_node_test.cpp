// rostest of depth_node: publishes keyframes of a synthetic textured block along an arc
// (ground-truth poses, analytic renders with exact depth) plus malformed keyframes, waits
// for each acknowledgement (lockstep), and checks the depth maps against the true depth;
// then depth/flush publishes the references still pending.
#include <chrono>
#include <cmath>
#include <map>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <cv_bridge/cv_bridge.h>
#include <gtest/gtest.h>
#include <ros/ros.h>
#include <rosgraph_msgs/Log.h>
#include <sensor_msgs/image_encodings.h>
#include <std_srvs/Trigger.h>

#include "active_mvs/DepthMap.h"
#include "active_mvs/Keyframe.h"
#include "active_mvs/depth/synthetic_views.h"
#include "active_mvs/ros/conversions.h"
#include "depth_feeder.h"

namespace c = active_mvs::common;
namespace d = active_mvs::depth;

namespace {

std::vector<d::TexturedRect> block() {
  const double texel_m = 0.06;
  return {d::texturedRect({-6, -4, 0}, {12, 0, 0}, {0, 0, 8}, texel_m, 1),      // front (y = -4)
          d::texturedRect({6, -4, 0}, {0, 8, 0}, {0, 0, 8}, texel_m, 2),        // right (x = 6)
          d::texturedRect({-40, -40, 0}, {80, 0, 0}, {0, 80, 0}, texel_m, 3)};  // ground
}

active_mvs::Keyframe toMsg(std::uint32_t id, const c::PinholeCamera& cam, const c::Transform& T,
                           const cv::Mat& gray) {
  active_mvs::Keyframe kf;
  kf.header.stamp = ros::Time(1.0 + id);
  kf.header.frame_id = "camera_left_optical";
  kf.id = id;
  kf.pose = active_mvs::ros_conv::poseFromTransform(T);
  kf.camera_info = active_mvs::ros_conv::cameraInfoFromCamera(cam, kf.header);
  kf.image = *cv_bridge::CvImage(kf.header, sensor_msgs::image_encodings::MONO8, gray).toImageMsg();
  for (std::uint32_t k = 1; k <= 6 && k <= id; ++k) {
    kf.covisible_ids.push_back(id - k);
    kf.covisible_weights.push_back(100 - k);
  }
  return kf;
}

}  // namespace

TEST(DepthNode, DepthMapsMatchTheTruthAndBadKeyframesAreSkipped) {
  ros::NodeHandle nh;
  // depth_node's log lines (depth_node.test logs every skip: warn_period_s 0).
  std::mutex log_mutex;
  std::vector<std::string> log_lines;
  const ros::Subscriber rosout =
      nh.subscribe<rosgraph_msgs::Log>("/rosout", 100, [&](const rosgraph_msgs::LogConstPtr& m) {
        std::lock_guard<std::mutex> lock(log_mutex);
        if (m->name == "/depth_node") log_lines.push_back(m->msg);
      });
  auto waitForLog = [&](const std::string& text, double timeout_s) {
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    while (std::chrono::steady_clock::now() < end) {
      {
        std::lock_guard<std::mutex> lock(log_mutex);
        for (const std::string& line : log_lines)
          if (line.find(text) != std::string::npos) return true;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return false;
  };
  active_mvs::test::DepthFeeder feeder(nh);
  ASSERT_TRUE(feeder.waitForConnections()) << "depth_node is not connected";
  auto sendAndWait = [&](const active_mvs::Keyframe& kf) {
    EXPECT_TRUE(feeder.sendAndWait(kf)) << "no ack for keyframe " << kf.id;
    EXPECT_EQ(feeder.lastAck(), kf.id);
  };

  const c::PinholeCamera cam = c::PinholeCamera::fromHorizontalFov(400, 250, M_PI / 2);
  const auto rects = block();
  const Eigen::Vector3d center(1, -4, 3);
  std::map<std::uint32_t, cv::Mat> truth;
  const int n = 10;
  for (int i = 0; i < n; ++i) {
    const double th = -M_PI / 2 - 0.5 + 0.1 * i;
    const Eigen::Vector3d c_W = center + Eigen::Vector3d(14 * std::cos(th), 14 * std::sin(th), 0);
    const c::Transform T = d::lookAt(c_W, center);
    const d::SyntheticView v = d::renderRects(cam, T, rects);
    truth[i] = v.depth_m;
    if (i == 2) {
      // Malformed keyframes in between: camera_info size differs from the image, an
      // all-black image, a non-finite pose. Each is acknowledged and skipped.
      active_mvs::Keyframe bad = toMsg(100, cam, T, v.image);
      bad.camera_info.width = 640;
      sendAndWait(bad);
      sendAndWait(toMsg(101, cam, T, cv::Mat(cam.height(), cam.width(), CV_8U, cv::Scalar(0))));
      active_mvs::Keyframe nan_pose = toMsg(102, cam, T, v.image);
      nan_pose.pose.position.x = std::nan("");
      sendAndWait(nan_pose);
      // A 0x0 image: skipped with its reason (the reason was empty).
      active_mvs::Keyframe empty = toMsg(103, cam, T, v.image);
      empty.image.width = empty.image.height = empty.image.step = 0;
      empty.image.data.clear();
      sendAndWait(empty);
      EXPECT_TRUE(waitForLog("skipped keyframe 103: image is empty", 20.0))
          << "no log line gives the reason for skipping the empty image";
    }
    sendAndWait(toMsg(i, cam, T, v.image));
  }
  // With wait_keyframes = 5, keyframes 0 .. n-6 are processed.
  feeder.waitForMaps(static_cast<std::size_t>(n - 5));
  const auto& maps = feeder.maps();
  EXPECT_EQ(maps.size(), static_cast<std::size_t>(n - 5));
  EXPECT_EQ(maps.count(100) + maps.count(101) + maps.count(102), 0u);
  for (const auto& [id, m] : maps) {
    ASSERT_EQ(truth.count(id), 1u);
    const cv::Mat depth = cv_bridge::toCvCopy(m->depth)->image;
    const cv::Mat flags = cv_bridge::toCvCopy(m->flags)->image;
    ASSERT_EQ(depth.cols, cam.width());
    ASSERT_EQ(depth.rows, cam.height());
    EXPECT_FALSE(m->source_ids.empty());
    const cv::Mat& t = truth[id];
    int walls = 0, filled = 0, close = 0, flag_mismatch = 0, converged = 0, converged_close = 0;
    for (int y = 0; y < depth.rows; ++y) {
      for (int x = 0; x < depth.cols; ++x) {
        const float dd = depth.at<float>(y, x);
        flag_mismatch += std::isfinite(dd) != (flags.at<uchar>(y, x) != 0);
        const float tt = t.at<float>(y, x);
        // Wall pixels: closer than 20 m (the ground seen here is farther or steep).
        if (!std::isfinite(tt) || tt > 20.f || y > depth.rows * 0.8) continue;
        ++walls;
        if (!std::isfinite(dd)) continue;
        ++filled;
        const bool ok = std::abs(dd - tt) < 0.02f * tt;
        close += ok;
        if (flags.at<uchar>(y, x) & active_mvs::DepthMap::FLAG_CONVERGED) {
          ++converged;
          converged_close += ok;
        }
      }
    }
    EXPECT_EQ(flag_mismatch, 0) << "keyframe " << id;
    ASSERT_GT(walls, 0);
    EXPECT_GT(filled, 0.5 * walls) << "keyframe " << id;
    // Converged depths within 2 %; interpolated ones (coarser on this small camera) too,
    // mostly.
    EXPECT_GT(converged, 0.3 * walls) << "keyframe " << id;
    EXPECT_GT(converged_close, 0.9 * converged) << "keyframe " << id;
    EXPECT_GT(close, 0.85 * filled) << "keyframe " << id;
  }

  // The end of a mission: depth/flush publishes the references still waiting for later
  // keyframes, and says how many, and how many it has published in all (what the mission
  // supervisor waits for surfel_node to have received before it saves the model).
  std_srvs::Trigger flush;
  ASSERT_TRUE(ros::service::waitForService("depth/flush", ros::Duration(10.0)));
  ASSERT_TRUE(ros::service::call("depth/flush", flush));
  EXPECT_TRUE(flush.response.success);
  EXPECT_EQ(flush.response.message,
            "published 5 pending depth maps; " + std::to_string(n) + " depth maps in all");
  feeder.waitForMaps(static_cast<std::size_t>(n));
  EXPECT_EQ(feeder.maps().size(), static_cast<std::size_t>(n));
  for (int id = n - 5; id < n; ++id) {
    ASSERT_EQ(feeder.maps().count(id), 1u) << "keyframe " << id << " not flushed";
    const cv::Mat depth = cv_bridge::toCvCopy(feeder.maps().at(id)->depth)->image;
    EXPECT_EQ(depth.cols, cam.width());
    EXPECT_EQ(depth.rows, cam.height());
  }
  // Nothing left: a second flush publishes nothing.
  ASSERT_TRUE(ros::service::call("depth/flush", flush));
  EXPECT_EQ(flush.response.message,
            "published 0 pending depth maps; " + std::to_string(n) + " depth maps in all");
}

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "depth_node_test");
  ros::NodeHandle nh;
  return RUN_ALL_TESTS();
}
