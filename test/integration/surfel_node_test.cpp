// rostest of surfel_node: publishes depth maps of a synthetic box (analytic depth with a little
// noise, built here) and malformed ones, then checks the surfel cloud (fields, points on the
// true surface), a keyframe pose update, and the save_model service.
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <string>
#include <vector>

#include <cv_bridge/cv_bridge.h>
#include <gtest/gtest.h>
#include <ros/ros.h>
#include <sensor_msgs/PointCloud2.h>
#include <sensor_msgs/image_encodings.h>

#include "active_mvs/DepthMap.h"
#include "active_mvs/KeyframePoses.h"
#include "active_mvs/SaveModel.h"
#include "active_mvs/ros/cloud_conversions.h"
#include "active_mvs/ros/conversions.h"
#include "active_mvs/surfel/synthetic_frames.h"

namespace c = active_mvs::common;
namespace s = active_mvs::surfel;
namespace enc = sensor_msgs::image_encodings;

namespace {

std::vector<s::SyntheticRect> box() {
  std::vector<s::SyntheticRect> rects(3);
  rects[0].origin_W = {-3, 0, 0};  // front wall (y = 0)
  rects[0].axis_u_W = {6, 0, 0};
  rects[0].axis_v_W = {0, 0, 4};
  rects[1].origin_W = {3, 0, 0};  // right wall (x = 3)
  rects[1].axis_u_W = {0, 4, 0};
  rects[1].axis_v_W = {0, 0, 4};
  rects[2].origin_W = {-12, -12, 0};  // ground
  rects[2].axis_u_W = {24, 0, 0};
  rects[2].axis_v_W = {0, 24, 0};
  return rects;
}

active_mvs::DepthMap toMsg(const s::DepthFrame& f) {
  active_mvs::DepthMap m;
  m.header.stamp = ros::Time(1.0 + f.keyframe_id);
  m.header.frame_id = "world";
  m.keyframe_id = f.keyframe_id;
  m.pose = active_mvs::ros_conv::poseFromTransform(f.T_W_C);
  m.camera_info = active_mvs::ros_conv::cameraInfoFromCamera(f.camera, m.header);
  m.depth = *cv_bridge::CvImage(m.header, enc::TYPE_32FC1, f.depth_m).toImageMsg();
  m.variance = *cv_bridge::CvImage(m.header, enc::TYPE_32FC1, f.variance_m2).toImageMsg();
  m.image = *cv_bridge::CvImage(m.header, enc::MONO8, f.image).toImageMsg();
  m.flags = *cv_bridge::CvImage(m.header, enc::MONO8, f.flags).toImageMsg();
  return m;
}

struct CloudPoint {
  Eigen::Vector3d p, n;
  float radius, weight;
};

// The surfels of a cloud, read with the format's reader (which must accept it).
std::vector<CloudPoint> points(const sensor_msgs::PointCloud2& cloud) {
  std::vector<active_mvs::surfel::Surfel> surfels;
  std::string why;
  EXPECT_TRUE(active_mvs::ros_conv::surfelsFromCloud(cloud, &surfels, &why)) << why;
  std::vector<CloudPoint> out;
  for (const active_mvs::surfel::Surfel& sf : surfels) {
    out.push_back({sf.p_W.cast<double>(), sf.n_W.cast<double>(), sf.radius_m, sf.weight});
  }
  return out;
}

}  // namespace

TEST(SurfelNode, FusesDepthMapsSurvivesBadOnesAndSavesTheModel) {
  ros::NodeHandle nh;
  sensor_msgs::PointCloud2ConstPtr last_cloud;
  int clouds = 0;
  std::vector<ros::Time> stamps;  // of every cloud received
  ros::Subscriber cloud_sub = nh.subscribe<sensor_msgs::PointCloud2>(
      "surfel/surfels", 5, [&](const sensor_msgs::PointCloud2ConstPtr& m) {
        last_cloud = m;
        ++clouds;
        stamps.push_back(m->header.stamp);
      });
  ros::Publisher depth_pub = nh.advertise<active_mvs::DepthMap>("depth/depth_map", 10);
  ros::Publisher poses_pub = nh.advertise<active_mvs::KeyframePoses>("slam/keyframe_poses", 2);
  ASSERT_TRUE(ros::service::waitForService("surfel/save_model", ros::Duration(20.0)));
  const ros::WallTime connect_deadline = ros::WallTime::now() + ros::WallDuration(20.0);
  while (ros::ok() &&
         (depth_pub.getNumSubscribers() == 0 || poses_pub.getNumSubscribers() == 0 ||
          cloud_sub.getNumPublishers() == 0) &&
         ros::WallTime::now() < connect_deadline) {
    ros::WallDuration(0.05).sleep();
  }
  ASSERT_GT(depth_pub.getNumSubscribers(), 0u);

  // Publishes and waits for a cloud (publish_period_s = 0: one per accepted depth map);
  // returns whether one came.
  auto sendAndWait = [&](const active_mvs::DepthMap& m, double timeout_s) {
    const int before = clouds;
    depth_pub.publish(m);
    const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(timeout_s);
    while (ros::ok() && clouds == before && ros::WallTime::now() < deadline) {
      ros::spinOnce();
      ros::WallDuration(0.01).sleep();
    }
    return clouds > before;
  };
  // Publishes a malformed map tagged with its own stamp (the node copies the stamp of the
  // last accepted map into its cloud), then a good map with a fresh stamp, and waits for
  // the cloud of the good one: the node handles its input in order, so a wrong acceptance
  // of the bad map has shown by then, as a cloud with the tag or as a second cloud.
  double next_tag_s = 500.0, next_probe_s = 100.0;
  std::vector<ros::Time> tags;
  auto sendBad = [&](active_mvs::DepthMap bad, const active_mvs::DepthMap& probe) {
    bad.header.stamp = ros::Time(next_tag_s++);
    tags.push_back(bad.header.stamp);
    active_mvs::DepthMap good = probe;
    good.header.stamp = ros::Time(next_probe_s++);
    const int before = clouds;
    depth_pub.publish(bad);
    depth_pub.publish(good);
    const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(20.0);
    while (ros::ok() && (stamps.empty() || stamps.back() != good.header.stamp) &&
           ros::WallTime::now() < deadline) {
      ros::spinOnce();
      ros::WallDuration(0.01).sleep();
    }
    return !stamps.empty() && stamps.back() == good.header.stamp && clouds == before + 1;
  };

  const c::PinholeCamera cam = c::PinholeCamera::fromHorizontalFov(200, 150, M_PI / 2);
  const auto rects = box();
  const Eigen::Vector3d center(1, 1, 1.5);
  s::SyntheticNoise noise;
  noise.sigma_rel = 0.002;
  noise.interpolated_fraction = 0.3;
  std::vector<s::DepthFrame> frames;
  for (int i = 0; i < 5; ++i) {
    const double th = -M_PI / 2 + 0.15 * i;
    const Eigen::Vector3d c_W = center + Eigen::Vector3d(9 * std::cos(th), 9 * std::sin(th), 1.5);
    frames.push_back(
        s::renderSyntheticFrame(cam, s::lookAt(c_W, center), rects, noise, i, 1.0 + i));
  }
  for (int i = 0; i < 4; ++i) {
    EXPECT_TRUE(sendAndWait(toMsg(frames[i]), 20.0)) << "no cloud after depth map " << i;
  }

  // Malformed depth maps: rejected (no cloud carries their tag), the node lives on. Each is
  // followed by a good copy of map 4 (fused again: the weights grow, the surfels stay).
  const active_mvs::DepthMap probe = toMsg(frames[4]);
  active_mvs::DepthMap bad = probe;
  bad.camera_info.width = 640;
  EXPECT_TRUE(sendBad(bad, probe)) << "camera_info width";
  bad = probe;
  bad.variance.encoding = enc::MONO8;
  EXPECT_TRUE(sendBad(bad, probe)) << "variance encoding";
  bad = probe;
  bad.pose.position.x = std::nan("");
  EXPECT_TRUE(sendBad(bad, probe)) << "NaN pose";
  bad = probe;
  bad.depth = sensor_msgs::Image();
  EXPECT_TRUE(sendBad(bad, probe)) << "empty depth";
  bad = probe;
  bad.flags.data.resize(10);
  EXPECT_TRUE(sendBad(bad, probe)) << "truncated flags";
  bad = probe;
  bad.depth.step = 3;
  EXPECT_TRUE(sendBad(bad, probe)) << "depth step";
  bad = probe;
  bad.pose.position.x = 1e7;  // 10,000 km away: outside the exploration box (surfel_node.test)
  EXPECT_TRUE(sendBad(bad, probe)) << "camera outside the box";
  // A good map (flags declared 8UC1 instead of mono8: accepted too) after them.
  active_mvs::DepthMap good = toMsg(frames[4]);
  good.header.stamp = ros::Time(next_probe_s++);
  good.flags.encoding = enc::TYPE_8UC1;
  ASSERT_TRUE(sendAndWait(good, 20.0)) << "surfel_node died on a malformed map";
  EXPECT_EQ(last_cloud->header.stamp, good.header.stamp);

  // The cloud: the contract's fields, points on the box.
  ASSERT_TRUE(last_cloud);
  const sensor_msgs::PointCloud2 cloud = *last_cloud;
  EXPECT_EQ(cloud.header.frame_id, "world");
  const std::vector<std::string> names = {"x",        "y",   "z",      "normal_x", "normal_y",
                                          "normal_z", "rgb", "radius", "weight"};
  ASSERT_EQ(cloud.fields.size(), names.size());
  for (std::size_t i = 0; i < names.size(); ++i) {
    EXPECT_EQ(cloud.fields[i].name, names[i]);
    EXPECT_EQ(cloud.fields[i].datatype, sensor_msgs::PointField::FLOAT32);
    EXPECT_EQ(cloud.fields[i].count, 1u);
  }
  EXPECT_EQ(cloud.point_step, 36u);
  const std::vector<CloudPoint> pts = points(cloud);
  ASSERT_GT(pts.size(), 3000u);
  std::size_t near = 0, multi = 0;
  double sum2 = 0.0;
  for (const CloudPoint& p : pts) {
    const double d = s::distanceToRects(p.p, rects);
    sum2 += d * d;
    near += d < 0.05;
    multi += p.weight > 1.5f;
    EXPECT_NEAR(p.n.norm(), 1.0, 1e-3);
    EXPECT_GT(p.radius, 0.f);
    EXPECT_GT(p.weight, 0.f);
  }
  EXPECT_GT(near, 0.99 * pts.size());
  EXPECT_LT(std::sqrt(sum2 / pts.size()), 0.03);
  EXPECT_GT(multi, 0.5 * pts.size());  // views overlap: weights grew instead of duplicates

  // A pose update moves every keyframe 1 m along x: so do the surfels.
  active_mvs::KeyframePoses upd;
  for (const s::DepthFrame& f : frames) {
    c::Transform T = f.T_W_C;
    T.translation().x() += 1.0;
    upd.ids.push_back(f.keyframe_id);
    upd.poses.push_back(active_mvs::ros_conv::poseFromTransform(T));
  }
  {
    const int before = clouds;
    poses_pub.publish(upd);
    const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(10.0);
    while (ros::ok() && clouds == before && ros::WallTime::now() < deadline) {
      ros::spinOnce();
      ros::WallDuration(0.01).sleep();
    }
    ASSERT_GT(clouds, before) << "no cloud after the pose update";
    const std::vector<CloudPoint> moved = points(*last_cloud);
    ASSERT_EQ(moved.size(), pts.size());
    for (std::size_t i = 0; i < pts.size(); i += 97) {
      EXPECT_NEAR(moved[i].p.x() - pts[i].p.x(), 1.0, 1e-4);
      EXPECT_NEAR(moved[i].p.y(), pts[i].p.y(), 1e-4);
    }
  }

  // save_model writes a PLY with every surfel; an unwritable path fails with a message.
  active_mvs::SaveModel srv;
  srv.request.path = "/tmp/surfel_node_test_" + std::to_string(::getpid()) + ".ply";
  ASSERT_TRUE(ros::service::call("surfel/save_model", srv));
  EXPECT_TRUE(srv.response.success) << srv.response.message;
  std::ifstream ply(srv.request.path, std::ios::binary);
  ASSERT_TRUE(ply.good());
  std::string line;
  bool count_ok = false;
  while (std::getline(ply, line) && line != "end_header") {
    count_ok |= line == "element vertex " + std::to_string(pts.size());
  }
  EXPECT_TRUE(count_ok);
  std::remove(srv.request.path.c_str());
  srv.request.path = "/nonexistent_dir_amvs/model.ply";
  ASSERT_TRUE(ros::service::call("surfel/save_model", srv));
  EXPECT_FALSE(srv.response.success);
  EXPECT_NE(srv.response.message.find("cannot open"), std::string::npos) << srv.response.message;
  // A full disk is a failure with its cause (and /dev/full stays a device: written in place).
  if (::access("/dev/full", W_OK) == 0) {
    srv.request.path = "/dev/full";
    ASSERT_TRUE(ros::service::call("surfel/save_model", srv));
    EXPECT_FALSE(srv.response.success);
    EXPECT_NE(srv.response.message.find("No space left on device"), std::string::npos)
        << srv.response.message;
  }
  srv.request.path = "";
  ASSERT_TRUE(ros::service::call("surfel/save_model", srv));
  EXPECT_FALSE(srv.response.success);
  EXPECT_EQ(srv.response.message, "empty path");

  // No cloud ever carried the stamp of a malformed map.
  ros::spinOnce();
  for (const ros::Time& t : stamps) {
    EXPECT_EQ(std::count(tags.begin(), tags.end(), t), 0)
        << "a cloud of a malformed map, stamp " << t;
  }
}

// Run by surfel_node_throttled.test: publish_period_s = 2, publish_min_weight = 1.5.
TEST(SurfelNodeThrottled, PublishesAtMostOncePerPeriodAndOnlyHeavySurfels) {
  ros::NodeHandle nh;
  double period_s = 0.0, min_weight = 0.0;
  ASSERT_TRUE(ros::param::get("surfel_node/publish_period_s", period_s));
  ASSERT_TRUE(ros::param::get("surfel_node/publish_min_weight", min_weight));
  ASSERT_GT(period_s, 0.0);
  ASSERT_GT(min_weight, 1.0);  // more than one view's weight (sigma_max 1)
  std::vector<sensor_msgs::PointCloud2ConstPtr> clouds;
  ros::Subscriber cloud_sub = nh.subscribe<sensor_msgs::PointCloud2>(
      "surfel/surfels", 20,
      [&](const sensor_msgs::PointCloud2ConstPtr& m) { clouds.push_back(m); });
  ros::Publisher depth_pub = nh.advertise<active_mvs::DepthMap>("depth/depth_map", 10);
  ASSERT_TRUE(ros::service::waitForService("surfel/save_model", ros::Duration(20.0)));
  const ros::WallTime connect_deadline = ros::WallTime::now() + ros::WallDuration(20.0);
  while (ros::ok() && (depth_pub.getNumSubscribers() == 0 || cloud_sub.getNumPublishers() == 0) &&
         ros::WallTime::now() < connect_deadline) {
    ros::WallDuration(0.05).sleep();
  }
  ASSERT_GT(depth_pub.getNumSubscribers(), 0u);

  // Five overlapping views of the box, back to back.
  const c::PinholeCamera cam = c::PinholeCamera::fromHorizontalFov(200, 150, M_PI / 2);
  const auto rects = box();
  const Eigen::Vector3d center(1, 1, 1.5);
  const int n_maps = 5;
  const ros::WallTime t_send = ros::WallTime::now();
  for (int i = 0; i < n_maps; ++i) {
    const double th = -M_PI / 2 + 0.1 * i;
    const Eigen::Vector3d c_W = center + Eigen::Vector3d(9 * std::cos(th), 9 * std::sin(th), 1.5);
    depth_pub.publish(toMsg(s::renderSyntheticFrame(cam, s::lookAt(c_W, center), rects,
                                                    s::SyntheticNoise(), i, 1.0 + i)));
  }
  // The last map's cloud comes (from the timer, if the maps came within one period).
  const ros::Time last_stamp(1.0 + (n_maps - 1));
  const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(30.0);
  while (ros::ok() && (clouds.empty() || clouds.back()->header.stamp != last_stamp) &&
         ros::WallTime::now() < deadline) {
    ros::spinOnce();
    ros::WallDuration(0.01).sleep();
  }
  const double elapsed_s = (ros::WallTime::now() - t_send).toSec();
  ASSERT_FALSE(clouds.empty());
  ASSERT_EQ(clouds.back()->header.stamp, last_stamp) << "the last map was never published";
  // Publications are at least a period apart, so within elapsed_s there can be at most
  // 1 + elapsed_s / period of them (the first one is immediate).
  EXPECT_LE(clouds.size(), 1u + static_cast<std::size_t>(elapsed_s / period_s))
      << clouds.size() << " clouds in " << elapsed_s << " s";
  EXPECT_EQ(clouds.front()->header.stamp, ros::Time(1.0));  // the first map: at once
  // Only surfels of at least publish_min_weight: none after one view, some after five.
  std::size_t published = 0;
  for (const auto& cloud : clouds) {
    for (const CloudPoint& p : points(*cloud)) EXPECT_GE(p.weight, min_weight);
  }
  EXPECT_EQ(points(*clouds.front()).size(), 0u);
  published = points(*clouds.back()).size();
  EXPECT_GT(published, 1000u);
  // The saved model has every surfel, the light ones too.
  active_mvs::SaveModel srv;
  srv.request.path = "/tmp/surfel_node_throttled_" + std::to_string(::getpid()) + ".ply";
  ASSERT_TRUE(ros::service::call("surfel/save_model", srv));
  ASSERT_TRUE(srv.response.success) << srv.response.message;
  std::ifstream ply(srv.request.path, std::ios::binary);
  std::string line;
  std::size_t saved = 0;
  while (std::getline(ply, line) && line != "end_header") {
    if (line.rfind("element vertex ", 0) == 0) saved = std::stoul(line.substr(15));
  }
  std::remove(srv.request.path.c_str());
  EXPECT_GT(saved, published);
}

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "surfel_node_test");
  ros::NodeHandle nh;
  return RUN_ALL_TESTS();
}
