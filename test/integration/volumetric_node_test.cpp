// rostest of volumetric_node: publishes depth maps of a wall at y = 5.1 m (analytic, small
// camera), reads octomap/binary back with OctoMap and checks free / occupied / unknown at
// known points, checks the frontier markers, sends malformed depth maps, poses and surfels
// (the node must survive and keep its map), then a loop closure with surfels of a moved wall
// (the map must be re-initialised from them).
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include <cv_bridge/cv_bridge.h>
#include <gtest/gtest.h>
#include <octomap/OcTree.h>
#include <ros/ros.h>
#include <rosgraph_msgs/Log.h>
#include <sensor_msgs/PointCloud2.h>
#include <sensor_msgs/image_encodings.h>
#include <std_msgs/UInt32.h>
#include <visualization_msgs/MarkerArray.h>

#include "active_mvs/DepthMap.h"
#include "active_mvs/KeyframePoses.h"
#include "active_mvs/Octomap.h"
#include "active_mvs/SaveModel.h"
#include "active_mvs/ros/cloud_conversions.h"
#include "active_mvs/ros/conversions.h"
#include "active_mvs/ros/volumetric_server.h"
#include "bus_info.h"

namespace c = active_mvs::common;

namespace {

const c::PinholeCamera kCam = c::PinholeCamera::fromHorizontalFov(160, 120, M_PI / 2.0);

c::Transform lookingAlongY(const Eigen::Vector3d& c_W) {
  c::Transform T = c::Transform::Identity();
  T.linear().col(0) = Eigen::Vector3d::UnitX();
  T.linear().col(1) = -Eigen::Vector3d::UnitZ();
  T.linear().col(2) = Eigen::Vector3d::UnitY();
  T.translation() = c_W;
  return T;
}

cv::Mat wallDepth(const c::Transform& T_W_C, double wall_y) {
  cv::Mat d(kCam.height(), kCam.width(), CV_32FC1);
  for (int y = 0; y < d.rows; ++y) {
    for (int x = 0; x < d.cols; ++x) {
      const Eigen::Vector3d ray = T_W_C.linear() * kCam.unproject(Eigen::Vector2d(x, y), 1.0);
      const double s = (wall_y - T_W_C.translation().y()) / ray.y();
      d.at<float>(y, x) = s > 0 ? static_cast<float>(s) : std::numeric_limits<float>::quiet_NaN();
    }
  }
  return d;
}

active_mvs::DepthMap depthMsg(std::uint32_t id, const c::Transform& T, const cv::Mat& depth) {
  active_mvs::DepthMap m;
  m.header.stamp = ros::Time(1.0 + id);
  m.header.frame_id = "world";
  m.keyframe_id = id;
  m.pose = active_mvs::ros_conv::poseFromTransform(T);
  m.camera_info = active_mvs::ros_conv::cameraInfoFromCamera(kCam, m.header);
  m.depth =
      *cv_bridge::CvImage(m.header, sensor_msgs::image_encodings::TYPE_32FC1, depth).toImageMsg();
  return m;
}

bool waitFor(const std::function<bool()>& done, double timeout_s) {
  const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(timeout_s);
  while (ros::ok() && !done() && ros::WallTime::now() < deadline) {
    ros::spinOnce();
    ros::WallDuration(0.01).sleep();
  }
  return done();
}

// 0 unknown, 1 free, 2 occupied in a tree read from the message.
int stateAt(const octomap::OcTree& tree, double x, double y, double z) {
  const octomap::OcTreeNode* n = tree.search(x, y, z);
  if (n == nullptr) return 0;
  return tree.isNodeOccupied(n) ? 2 : 1;
}

std::unique_ptr<octomap::OcTree> readTree(const active_mvs::Octomap& msg) {
  EXPECT_TRUE(msg.binary);
  EXPECT_EQ(msg.id, "OcTree");
  auto tree = std::make_unique<octomap::OcTree>(msg.resolution);
  if (msg.data.empty()) return tree;
  std::string data(reinterpret_cast<const char*>(msg.data.data()), msg.data.size());
  std::istringstream s(data);
  tree->readBinaryData(s);
  EXPECT_FALSE(s.fail());
  return tree;
}

sensor_msgs::PointCloud2 wallSurfels(double wall_y, const ros::Time& stamp) {
  std_msgs::Header header;
  header.stamp = stamp;
  header.frame_id = "world";
  std::vector<active_mvs::surfel::Surfel> surfels;
  for (double x = -3.5; x <= 3.5; x += 0.1) {
    for (double z = 0.1; z <= 3.9; z += 0.1) {
      active_mvs::surfel::Surfel s;
      s.p_W = Eigen::Vector3f(x, wall_y, z);
      s.n_W = Eigen::Vector3f(0.f, -1.f, 0.f);
      s.weight = 0.5f;
      surfels.push_back(s);
    }
  }
  return active_mvs::ros_conv::cloudFromSurfels(surfels, header);
}

}  // namespace

TEST(VolumetricNode, MapsWallsRejectsBadInputAndReinitialises) {
  ros::NodeHandle nh;
  active_mvs::OctomapConstPtr last;
  int maps = 0;
  std::vector<ros::Time> stamps;  // of every map received
  visualization_msgs::MarkerArrayConstPtr markers;
  ros::Subscriber map_sub = nh.subscribe<active_mvs::Octomap>(
      "octomap/binary", 10, [&](const active_mvs::OctomapConstPtr& m) {
        last = m;
        ++maps;
        stamps.push_back(m->header.stamp);
      });
  // The node's log: the loop closure message tells that the poses were handled.
  std::vector<std::string> log;
  ros::Subscriber log_sub =
      nh.subscribe<rosgraph_msgs::Log>("/rosout", 100, [&](const rosgraph_msgs::LogConstPtr& m) {
        if (m->name == "/volumetric_node") log.push_back(m->msg);
      });
  auto logged = [&](const std::string& text) {
    for (const std::string& l : log) {
      if (l.find(text) != std::string::npos) return true;
    }
    return false;
  };
  ros::Subscriber marker_sub = nh.subscribe<visualization_msgs::MarkerArray>(
      "octomap/frontiers", 10,
      [&](const visualization_msgs::MarkerArrayConstPtr& m) { markers = m; });
  // volumetric/ack: one per depth map received, rejected ones too, and per skipped keyframe.
  std::vector<std::uint32_t> acks;
  ros::Subscriber ack_sub = nh.subscribe<std_msgs::UInt32>(
      "volumetric/ack", 100, [&](const std_msgs::UInt32ConstPtr& m) { acks.push_back(m->data); });
  ros::Publisher depth_pub = nh.advertise<active_mvs::DepthMap>("depth/depth_map", 10);
  ros::Publisher skipped_pub = nh.advertise<std_msgs::UInt32>("depth/skipped", 10);
  ros::Publisher poses_pub = nh.advertise<active_mvs::KeyframePoses>("slam/keyframe_poses", 10);
  ros::Publisher surfel_pub = nh.advertise<sensor_msgs::PointCloud2>("surfel/surfels", 10);
  ASSERT_TRUE(waitFor(
      [&] {
        return depth_pub.getNumSubscribers() > 0 && poses_pub.getNumSubscribers() > 0 &&
               surfel_pub.getNumSubscribers() > 0 && skipped_pub.getNumSubscribers() > 0 &&
               map_sub.getNumPublishers() > 0 && marker_sub.getNumPublishers() > 0 && maps > 0;
      },
      20.0));
  // The node publishes markers only to subscribers it knows of, and logs to /rosout: wait
  // until its side of both connections exists.
  ASSERT_TRUE(waitFor(
      [&] {
        return active_mvs_test::publisherConnectedToMe("/volumetric_node", "/octomap/frontiers") &&
               active_mvs_test::publisherConnectedToMe("/volumetric_node", "/rosout") &&
               active_mvs_test::publisherConnectedToMe("/volumetric_node", "/volumetric/ack");
      },
      20.0));

  // The latched empty map first.
  ASSERT_TRUE(last);
  EXPECT_NEAR(last->resolution, 0.2, 1e-12);

  // Three views of the wall.
  const std::vector<c::Transform> views = {lookingAlongY({0.0, 0.0, 2.0}),
                                           lookingAlongY({1.5, 0.5, 2.0}),
                                           lookingAlongY({-1.5, 0.5, 1.5})};
  for (std::size_t i = 0; i < views.size(); ++i) {
    const int before = maps;
    depth_pub.publish(depthMsg(i, views[i], wallDepth(views[i], 5.1)));
    ASSERT_TRUE(waitFor([&] { return maps > before; }, 10.0)) << "depth map " << i;
  }
  {
    auto tree = readTree(*last);
    EXPECT_EQ(stateAt(*tree, 0.0, 2.5, 2.0), 1);
    EXPECT_EQ(stateAt(*tree, 1.0, 4.5, 2.5), 1);
    EXPECT_EQ(stateAt(*tree, 0.0, 5.1, 2.0), 2);
    EXPECT_EQ(stateAt(*tree, 2.0, 5.1, 1.0), 2);
    EXPECT_EQ(stateAt(*tree, 0.0, 5.7, 2.0), 0);
    EXPECT_EQ(stateAt(*tree, -3.9, 0.2, 3.9), 0);  // outside every frustum
  }
  {
    // The same through the planner's path: the message into a VolumetricMap.
    active_mvs::volumetric::VolumetricMap::Config cfg;
    cfg.bbox.min_W = Eigen::Vector3d(-4.0, -0.6, 0.0);
    cfg.bbox.max_W = Eigen::Vector3d(4.0, 8.0, 4.0);
    active_mvs::volumetric::VolumetricMap map(cfg);
    std::string why;
    ASSERT_TRUE(active_mvs::volumetric_ros::fromOctomapMsg(*last, &map, &why)) << why;
    using S = active_mvs::volumetric::VoxelState;
    EXPECT_EQ(map.state({0.0, 2.5, 2.0}), S::kFree);
    EXPECT_EQ(map.state({0.0, 5.1, 2.0}), S::kOccupied);
    EXPECT_GT(map.numFrontiers(), 20u);
    EXPECT_FALSE(map.frontierClusters().empty());
    active_mvs::Octomap bad = *last;
    bad.resolution = 0.1;
    EXPECT_FALSE(active_mvs::volumetric_ros::fromOctomapMsg(bad, &map, &why));
    bad = *last;
    bad.binary = false;
    EXPECT_FALSE(active_mvs::volumetric_ros::fromOctomapMsg(bad, &map, &why));
  }
  ASSERT_TRUE(waitFor([&] { return markers && markers->markers.size() > 1; }, 5.0));
  std::size_t cubes = 0;
  for (const auto& m : markers->markers) {
    if (m.action != visualization_msgs::Marker::ADD) continue;
    EXPECT_EQ(m.type, visualization_msgs::Marker::CUBE_LIST);
    EXPECT_FALSE(m.points.empty());
    cubes += m.points.size();
  }
  EXPECT_GT(cubes, 20u);

  {
    // A viewer that connects late (rviz at a mission's end, when no depth map comes any more)
    // is sent the current occupied voxels and frontiers at once, and no new map is made.
    const int maps_before = maps;
    const std::size_t marker_count = markers->markers.size();
    marker_sub.shutdown();  // a fresh connection below, as a new viewer has
    sensor_msgs::PointCloud2ConstPtr occupied;
    visualization_msgs::MarkerArrayConstPtr late_markers;
    ros::Subscriber occupied_sub = nh.subscribe<sensor_msgs::PointCloud2>(
        "octomap/occupied", 1, [&](const sensor_msgs::PointCloud2ConstPtr& m) { occupied = m; });
    ros::Subscriber late_sub = nh.subscribe<visualization_msgs::MarkerArray>(
        "octomap/frontiers", 1,
        [&](const visualization_msgs::MarkerArrayConstPtr& m) { late_markers = m; });
    ASSERT_TRUE(waitFor([&] { return occupied && late_markers; }, 10.0));
    EXPECT_EQ(maps, maps_before);
    EXPECT_EQ(occupied->header.frame_id, "world");
    EXPECT_GT(occupied->width * occupied->height, 50u);  // the wall, 0.2 m voxels
    EXPECT_EQ(late_markers->markers.size(), marker_count);
  }

  {
    // octomap/save writes a .bt file that OctoMap reads back.
    active_mvs::SaveModel srv;
    srv.request.path = "/tmp/volumetric_node_test_" + std::to_string(::getpid()) + ".bt";
    ASSERT_TRUE(ros::service::call("octomap/save", srv));
    EXPECT_TRUE(srv.response.success) << srv.response.message;
    octomap::OcTree tree(0.1);
    ASSERT_TRUE(tree.readBinary(srv.request.path));
    EXPECT_NEAR(tree.getResolution(), 0.2, 1e-12);
    EXPECT_EQ(tree.getNumLeafNodes(), readTree(*last)->getNumLeafNodes());
    std::remove(srv.request.path.c_str());
    srv.request.path = "/nonexistent_dir/x.bt";
    ASSERT_TRUE(ros::service::call("octomap/save", srv));
    EXPECT_FALSE(srv.response.success);
    EXPECT_NE(srv.response.message.find("No such file or directory"), std::string::npos)
        << srv.response.message;
    // A full disk is a failure with its cause, not a success with an empty file.
    if (::access("/dev/full", W_OK) == 0) {
      srv.request.path = "/dev/full";
      ASSERT_TRUE(ros::service::call("octomap/save", srv));
      EXPECT_FALSE(srv.response.success);
      EXPECT_NE(srv.response.message.find("No space left on device"), std::string::npos)
          << srv.response.message;
    }
    srv.request.path = "";
    ASSERT_TRUE(ros::service::call("octomap/save", srv));
    EXPECT_FALSE(srv.response.success);
    EXPECT_EQ(srv.response.message, "empty path");
  }

  // Malformed depth maps: none may change the map; the node must stay alive. Each one carries
  // a stamp of its own (the node stamps its map with the depth map's stamp), and a good map
  // follows them: the node handles the depth maps in order, so by the time the good map's
  // octomap arrives, a wrongly accepted one has shown as a map with its tag.
  const int before_bad = maps;
  std::vector<ros::Time> tags;
  auto tagged = [&](active_mvs::DepthMap m) {
    m.header.stamp = ros::Time(500.0 + static_cast<double>(tags.size()));
    tags.push_back(m.header.stamp);
    return m;
  };
  {
    active_mvs::DepthMap m = depthMsg(10, views[0], wallDepth(views[0], 5.1));
    cv::Mat small(60, 80, CV_32FC1, cv::Scalar(3.0));
    m.depth = *cv_bridge::CvImage(m.header, "32FC1", small).toImageMsg();  // size mismatch
    depth_pub.publish(tagged(m));
    m = depthMsg(11, views[0], wallDepth(views[0], 3.1));
    m.pose.position.x = std::numeric_limits<double>::quiet_NaN();  // NaN pose
    depth_pub.publish(tagged(m));
    m = depthMsg(12, views[0], wallDepth(views[0], 3.1));
    m.depth = sensor_msgs::Image();  // empty
    m.depth.encoding = "32FC1";
    depth_pub.publish(tagged(m));
    m = depthMsg(13, views[0], wallDepth(views[0], 3.1));
    m.depth.data.resize(m.depth.data.size() / 2);  // truncated
    depth_pub.publish(tagged(m));
    m = depthMsg(14, views[0], wallDepth(views[0], 3.1));
    m.depth.encoding = "16UC1";
    depth_pub.publish(tagged(m));
    m = depthMsg(15, views[0],
                 cv::Mat(kCam.height(), kCam.width(), CV_32FC1,
                         cv::Scalar(std::numeric_limits<float>::quiet_NaN())));  // no depth
    depth_pub.publish(tagged(m));
    active_mvs::KeyframePoses bad_poses;
    bad_poses.loop_closure = true;
    bad_poses.ids = {1, 2};
    bad_poses.poses.resize(1);
    poses_pub.publish(bad_poses);
    // Its tag shows if it re-initialises the map (before the next cloud on this topic).
    sensor_msgs::PointCloud2 bad_cloud = wallSurfels(6.1, ros::Time(200.0));
    tags.push_back(bad_cloud.header.stamp);
    bad_cloud.data.resize(7);
    surfel_pub.publish(bad_cloud);
  }
  {
    const c::Transform T = lookingAlongY({0.5, 1.0, 2.5});
    const active_mvs::DepthMap good = depthMsg(20, T, wallDepth(T, 5.1));
    depth_pub.publish(good);
    ASSERT_TRUE(
        waitFor([&] { return !stamps.empty() && stamps.back() == good.header.stamp; }, 10.0))
        << "node dead after bad input";
    EXPECT_EQ(maps, before_bad + 1) << "a malformed input changed the map";
    // Every depth map acknowledged once, in order, the rejected ones included (an ack
    // releases only its own keyframe in the simulator's gate); a skipped keyframe too.
    skipped_pub.publish([] {
      std_msgs::UInt32 id;
      id.data = 30;
      return id;
    }());
    const std::vector<std::uint32_t> expected_acks = {0, 1, 2, 10, 11, 12, 13, 14, 15, 20, 30};
    ASSERT_TRUE(waitFor([&] { return acks.size() >= expected_acks.size(); }, 10.0))
        << acks.size() << " acks";
    EXPECT_EQ(acks, expected_acks);
    auto tree = readTree(*last);
    EXPECT_EQ(stateAt(*tree, 0.0, 5.1, 2.0), 2);  // the map was kept
    EXPECT_EQ(stateAt(*tree, 0.0, 3.05, 2.0), 1);
  }

  // Loop closure: the wall moved to y = 6.1 in the deformed surfels, which surfel_node
  // publishes after the loop closure.
  {
    int before = maps;
    active_mvs::KeyframePoses poses;
    poses.header.stamp = ros::Time(99.0);
    poses.loop_closure = true;
    poses.ids = {0, 1, 2};
    for (const auto& T : views) poses.poses.push_back(active_mvs::ros_conv::poseFromTransform(T));
    // A keyframe the node has no depth map of: its pose is not kept (nor counted as used).
    poses.ids.push_back(777);
    poses.poses.push_back(active_mvs::ros_conv::poseFromTransform(views[0]));
    poses_pub.publish(poses);
    // Different topics: the poses must be handled before the cloud comes.
    ASSERT_TRUE(waitFor([&] { return logged("volumetric_node: loop closure (3 poses)"); }, 10.0));
    EXPECT_TRUE(logged("ignored 1 pose(s) of keyframes without a depth map here"));
    EXPECT_EQ(maps, before) << "a loop closure alone must not change the map";
    surfel_pub.publish(wallSurfels(6.1, ros::Time(100.0)));
    ASSERT_TRUE(waitFor([&] { return maps > before; }, 10.0)) << "no re-initialisation";
    auto tree = readTree(*last);
    EXPECT_EQ(stateAt(*tree, 0.0, 6.1, 2.0), 2);
    EXPECT_EQ(stateAt(*tree, 1.0, 6.1, 3.0), 2);
    EXPECT_EQ(stateAt(*tree, 0.0, 5.1, 2.0), 1);  // the old wall is free now
    EXPECT_EQ(stateAt(*tree, 0.0, 3.0, 2.0), 1);
    EXPECT_EQ(stateAt(*tree, 0.0, 6.9, 2.0), 0);
    // reinit_clouds = 2: the next cloud re-initialises once more, the one after does not.
    before = maps;
    surfel_pub.publish(wallSurfels(6.5, ros::Time(101.0)));
    ASSERT_TRUE(waitFor([&] { return maps > before; }, 10.0)) << "no second re-initialisation";
    tree = readTree(*last);
    EXPECT_EQ(stateAt(*tree, 0.0, 6.5, 2.0), 2);
    EXPECT_EQ(stateAt(*tree, 0.0, 6.1, 2.0), 1);
    // The third cloud: once the node has read it (its own count), a depth map sent after it
    // is handled after it; that map's octomap must be the only map since.
    before = maps;
    const long clouds = active_mvs_test::messagesReceived("/volumetric_node", "/surfel/surfels");
    ASSERT_GE(clouds, 3);
    surfel_pub.publish(wallSurfels(7.1, ros::Time(102.0)));
    ASSERT_TRUE(waitFor(
        [&] {
          return active_mvs_test::messagesReceived("/volumetric_node", "/surfel/surfels") > clouds;
        },
        10.0));
    const c::Transform T = lookingAlongY({0.0, 0.0, 2.0});
    active_mvs::DepthMap after = depthMsg(21, T, wallDepth(T, 6.5));
    after.header.stamp = ros::Time(103.0);
    depth_pub.publish(after);
    ASSERT_TRUE(waitFor([&] { return maps > before; }, 10.0));
    EXPECT_EQ(maps, before + 1) << "a third cloud re-initialised the map";
    EXPECT_EQ(stamps.back(), after.header.stamp);
    tree = readTree(*last);
    EXPECT_EQ(stateAt(*tree, 0.0, 7.1, 2.0), 0);  // not from the third cloud
  }
  // The malformed loop closure (ids and poses of different lengths) was rejected, and no
  // map ever carried the stamp of a malformed input.
  EXPECT_TRUE(logged("volumetric_node: rejected keyframe poses: 2 ids, 1 poses"));
  for (const ros::Time& t : stamps) {
    EXPECT_EQ(std::count(tags.begin(), tags.end(), t), 0)
        << "a map from a malformed input, stamp " << t;
  }
}

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "volumetric_node_test");
  ros::NodeHandle nh;
  return RUN_ALL_TESTS();
}
