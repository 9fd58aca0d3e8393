// rostest of surfel_node: publishes depth maps of a synthetic box (analytic depth with a little
// noise, built here) and malformed ones, then checks the surfel cloud (fields, points on the
// true surface), a keyframe pose update, and the save_model service.
#include <unistd.h>

#include <cmath>
#include <fstream>
#include <string>

#include <cv_bridge/cv_bridge.h>
#include <gtest/gtest.h>
#include <ros/ros.h>
#include <sensor_msgs/PointCloud2.h>
#include <sensor_msgs/image_encodings.h>
#include <sensor_msgs/point_cloud2_iterator.h>

#include "active_mvs/DepthMap.h"
#include "active_mvs/KeyframePoses.h"
#include "active_mvs/SaveModel.h"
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

std::vector<CloudPoint> points(const sensor_msgs::PointCloud2& cloud) {
  std::vector<CloudPoint> out;
  sensor_msgs::PointCloud2ConstIterator<float> x(cloud, "x"), nx(cloud, "normal_x"),
      r(cloud, "radius"), w(cloud, "weight");
  for (; x != x.end(); ++x, ++nx, ++r, ++w) {
    out.push_back(
        {Eigen::Vector3d(x[0], x[1], x[2]), Eigen::Vector3d(nx[0], nx[1], nx[2]), *r, *w});
  }
  return out;
}

}  // namespace

TEST(SurfelNode, FusesDepthMapsSurvivesBadOnesAndSavesTheModel) {
  ros::NodeHandle nh;
  sensor_msgs::PointCloud2ConstPtr last_cloud;
  int clouds = 0;
  ros::Subscriber cloud_sub = nh.subscribe<sensor_msgs::PointCloud2>(
      "surfel/surfels", 5, [&](const sensor_msgs::PointCloud2ConstPtr& m) {
        last_cloud = m;
        ++clouds;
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

  // Malformed depth maps: rejected (no cloud), the node lives on.
  active_mvs::DepthMap bad = toMsg(frames[4]);
  bad.camera_info.width = 640;
  EXPECT_FALSE(sendAndWait(bad, 1.0));
  bad = toMsg(frames[4]);
  bad.variance.encoding = enc::MONO8;
  EXPECT_FALSE(sendAndWait(bad, 1.0));
  bad = toMsg(frames[4]);
  bad.pose.position.x = std::nan("");
  EXPECT_FALSE(sendAndWait(bad, 1.0));
  bad = toMsg(frames[4]);
  bad.depth = sensor_msgs::Image();
  EXPECT_FALSE(sendAndWait(bad, 1.0));
  bad = toMsg(frames[4]);
  bad.flags.data.resize(10);
  EXPECT_FALSE(sendAndWait(bad, 1.0));
  bad = toMsg(frames[4]);
  bad.depth.step = 3;
  EXPECT_FALSE(sendAndWait(bad, 1.0));
  // A good map (flags declared 8UC1 instead of mono8: accepted too) after them.
  active_mvs::DepthMap good = toMsg(frames[4]);
  good.flags.encoding = enc::TYPE_8UC1;
  ASSERT_TRUE(sendAndWait(good, 20.0)) << "surfel_node died on a malformed map";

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
}

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "surfel_node_test");
  ros::NodeHandle nh;
  return RUN_ALL_TESTS();
}
