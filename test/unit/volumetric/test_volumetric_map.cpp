// Unit tests of volumetric::VolumetricMap on analytic depth maps of planes (small cameras,
// small boxes: milliseconds each).
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <sstream>
#include <string>

#include <gtest/gtest.h>
#include <octomap/OcTree.h>

#include "active_mvs/volumetric/volumetric_map.h"

namespace c = active_mvs::common;
namespace v = active_mvs::volumetric;

namespace {

// A camera at c_W looking along world +y (optical x = world x, optical y = world -z).
c::Transform lookingAlongY(const Eigen::Vector3d& c_W) {
  c::Transform T = c::Transform::Identity();
  Eigen::Matrix3d R;
  R.col(0) = Eigen::Vector3d::UnitX();
  R.col(1) = -Eigen::Vector3d::UnitZ();
  R.col(2) = Eigen::Vector3d::UnitY();
  T.linear() = R;
  T.translation() = c_W;
  return T;
}

// Depth map of the plane y = wall_y seen by camera at T_W_C (NaN where it is not ahead).
cv::Mat planeDepth(const c::PinholeCamera& cam, const c::Transform& T_W_C, double wall_y) {
  cv::Mat d(cam.height(), cam.width(), CV_32FC1);
  for (int y = 0; y < cam.height(); ++y) {
    for (int x = 0; x < cam.width(); ++x) {
      const Eigen::Vector3d ray_W = T_W_C.linear() * cam.unproject(Eigen::Vector2d(x, y), 1.0);
      const double s = (wall_y - T_W_C.translation().y()) / ray_W.y();
      d.at<float>(y, x) = s > 0.0 ? static_cast<float>(s) : std::numeric_limits<float>::quiet_NaN();
    }
  }
  return d;
}

v::VolumetricMap::Config smallConfig() {
  v::VolumetricMap::Config cfg;
  cfg.resolution_m = 0.2;
  cfg.bbox.min_W = Eigen::Vector3d(-4.0, -0.6, 0.0);
  cfg.bbox.max_W = Eigen::Vector3d(4.0, 8.0, 4.0);
  cfg.pixel_stride = 1;
  cfg.max_range_m = 20.0;
  // OctoMap's rules; the tests of the fill and the blocking switch them on.
  cfg.free_fill_radius_deg = 0.0;
  cfg.ray_block_probability = 0.0;
  cfg.body_radius_m = 0.0;
  return cfg;
}

const c::PinholeCamera kCam = c::PinholeCamera::fromHorizontalFov(160, 120, M_PI / 2.0);

// The wall at y = 5.1 (mid-voxel) seen from (0, 0, 2).
struct WallFixture : ::testing::Test {
  WallFixture() : map(smallConfig()) {
    T = lookingAlongY(Eigen::Vector3d(0.0, 0.0, 2.0));
    std::string why;
    EXPECT_TRUE(map.integrateDepth(planeDepth(kCam, T, 5.1), kCam, T, &stats, &why)) << why;
  }
  v::VolumetricMap map;
  c::Transform T;
  v::IntegrationStats stats;
};

}  // namespace

TEST(VolumetricConfig, NoDefaultBox) {
  // The space to explore is the scene's: a default configuration has no box and is refused.
  v::VolumetricMap::Config cfg;
  std::string why;
  EXPECT_FALSE(cfg.isValid(&why));
  EXPECT_NE(why.find("bbox is not set"), std::string::npos) << why;
  EXPECT_THROW(v::VolumetricMap{cfg}, std::invalid_argument);
  cfg.bbox.min_W = Eigen::Vector3d(0.0, 0.0, 0.0);  // one corner only
  EXPECT_FALSE(cfg.isValid(&why));
  EXPECT_NE(why.find("finite"), std::string::npos) << why;
}

TEST(VolumetricConfig, InvalidFieldsAreNamed) {
  v::VolumetricMap::Config cfg = smallConfig();
  std::string why;
  EXPECT_TRUE(cfg.isValid(&why)) << why;
  cfg.resolution_m = 0.0;
  EXPECT_FALSE(cfg.isValid(&why));
  EXPECT_NE(why.find("resolution_m"), std::string::npos) << why;
  EXPECT_THROW(v::VolumetricMap{cfg}, std::invalid_argument);
  cfg = smallConfig();
  cfg.free_fill_radius_deg = -1.0;
  EXPECT_FALSE(cfg.isValid(&why));
  EXPECT_NE(why.find("free_fill_radius_deg"), std::string::npos) << why;
  cfg = smallConfig();
  cfg.free_fill_margin_m = std::nan("");
  EXPECT_FALSE(cfg.isValid(&why));
  EXPECT_NE(why.find("free_fill_margin_m"), std::string::npos) << why;
  cfg = smallConfig();
  cfg.ray_block_probability = 0.4;  // below the occupancy threshold
  EXPECT_FALSE(cfg.isValid(&why));
  EXPECT_NE(why.find("ray_block_probability"), std::string::npos) << why;
  cfg = smallConfig();
  cfg.bbox.max_W.x() = cfg.bbox.min_W.x();
  EXPECT_FALSE(cfg.isValid(&why));
  EXPECT_NE(why.find("bbox"), std::string::npos) << why;
  cfg = smallConfig();
  cfg.pixel_stride = 0;
  EXPECT_FALSE(cfg.isValid(&why));
  EXPECT_NE(why.find("pixel_stride"), std::string::npos) << why;
  cfg = smallConfig();
  cfg.prob_hit = 0.4;
  EXPECT_FALSE(cfg.isValid(&why));
  EXPECT_NE(why.find("prob_hit"), std::string::npos) << why;
  cfg = smallConfig();
  cfg.free_no_depth_range_m = cfg.max_range_m + 1.0;
  EXPECT_FALSE(cfg.isValid(&why));
}

TEST_F(WallFixture, FreeInFrontOccupiedAtUnknownBehind) {
  EXPECT_GT(stats.rays, 100u);
  EXPECT_EQ(stats.pixels_nan, 0u);
  for (double x : {-1.0, 0.0, 1.3}) {
    for (double z : {1.5, 2.0, 2.7}) {
      for (double y : {1.0, 2.5, 4.5}) {
        EXPECT_EQ(map.state({x, y, z}), v::VoxelState::kFree) << x << " " << y << " " << z;
      }
      EXPECT_EQ(map.state({x, 5.1, z}), v::VoxelState::kOccupied) << x << " " << z;
      EXPECT_EQ(map.state({x, 5.7, z}), v::VoxelState::kUnknown) << x << " " << z;
    }
  }
  // Outside the frustum: unknown.
  EXPECT_EQ(map.state({3.5, 1.0, 2.0}), v::VoxelState::kUnknown);
  // Counts agree with a box query and with the explored fraction.
  const v::StateCounts box = map.boxCounts();
  const v::StateCounts q = map.countInBox(map.config().bbox);
  EXPECT_EQ(box.free, q.free);
  EXPECT_EQ(box.occupied, q.occupied);
  EXPECT_EQ(box.unknown, q.unknown);
  EXPECT_NEAR(map.exploredFraction(),
              static_cast<double>(box.free + box.occupied) / static_cast<double>(box.total()),
              1e-12);
  EXPECT_GT(box.occupied, 100u);
}

TEST_F(WallFixture, SavesTheMapOrSaysWhyNot) {
  const std::string path = "/tmp/amvs_test_volumetric_" + std::to_string(::getpid()) + ".bt";
  std::string why;
  ASSERT_TRUE(map.writeFile(path, &why)) << why;
  octomap::OcTree tree(0.1);
  ASSERT_TRUE(tree.readBinary(path));
  EXPECT_EQ(tree.getNumLeafNodes(), map.numLeafNodes());
  std::remove(path.c_str());
  EXPECT_FALSE(map.writeFile("/nonexistent_amvs_dir/map.bt", &why));
  EXPECT_NE(why.find("No such file or directory"), std::string::npos) << why;
  if (::access("/dev/full", W_OK) == 0) {
    EXPECT_FALSE(map.writeFile("/dev/full", &why));  // was "success", a 0-byte file
    EXPECT_NE(why.find("No space left on device"), std::string::npos) << why;
  }
}

TEST_F(WallFixture, ExploredFractionGrows) {
  const double e1 = map.exploredFraction();
  EXPECT_GT(e1, 0.05);
  EXPECT_LT(e1, 0.9);
  const c::Transform T2 = lookingAlongY(Eigen::Vector3d(2.5, 0.5, 2.0));
  ASSERT_TRUE(map.integrateDepth(planeDepth(kCam, T2, 5.1), kCam, T2));
  EXPECT_GT(map.exploredFraction(), e1 + 0.01);
  // Re-integrating the same view changes nothing in the states.
  const v::StateCounts before = map.boxCounts();
  v::IntegrationStats st;
  ASSERT_TRUE(map.integrateDepth(planeDepth(kCam, T2, 5.1), kCam, T2, &st));
  EXPECT_EQ(map.boxCounts().free, before.free);
  EXPECT_EQ(st.changed_in_box, 0u);
}

TEST_F(WallFixture, FrontiersAreFreeVoxelsNextToUnknown) {
  const std::vector<Eigen::Vector3d> fr = map.frontierVoxels();
  ASSERT_GT(fr.size(), 50u);
  EXPECT_EQ(fr.size(), map.numFrontiers());
  const double r = map.config().resolution_m;
  const v::BoundingBox& box = map.config().bbox;
  for (const Eigen::Vector3d& p : fr) {
    ASSERT_EQ(map.state(p), v::VoxelState::kFree);
    bool next_to_unknown = false;
    for (int axis = 0; axis < 3; ++axis) {
      for (double s : {-r, r}) {
        Eigen::Vector3d q = p;
        q[axis] += s;
        if (box.contains(q) && map.state(q) == v::VoxelState::kUnknown) next_to_unknown = true;
      }
    }
    ASSERT_TRUE(next_to_unknown) << p.transpose();
    ASSERT_TRUE(map.isFrontier(p)) << p.transpose();
  }
  // isFrontier is false for free voxels that are not frontiers, unknown and occupied ones,
  // and outside the box; its count over the box equals numFrontiers.
  std::size_t counted = 0, free_not_frontier = 0;
  for (double x = box.min_W.x() + 0.5 * r; x < box.max_W.x(); x += r)
    for (double y = box.min_W.y() + 0.5 * r; y < box.max_W.y(); y += r)
      for (double z = box.min_W.z() + 0.5 * r; z < box.max_W.z(); z += r) {
        const Eigen::Vector3d p(x, y, z);
        if (map.isFrontier(p)) {
          ++counted;
          ASSERT_EQ(map.state(p), v::VoxelState::kFree);
        } else if (map.state(p) == v::VoxelState::kFree) {
          ++free_not_frontier;
        }
      }
  EXPECT_EQ(counted, map.numFrontiers());
  EXPECT_GT(free_not_frontier, 0u);
  EXPECT_FALSE(map.isFrontier(box.max_W + Eigen::Vector3d::Constant(1.0)));
  // The incremental frontiers equal a full recomputation (through a serialisation round
  // trip, which rebuilds them from scratch).
  const c::Transform T2 = lookingAlongY(Eigen::Vector3d(-2.0, 1.0, 1.0));
  ASSERT_TRUE(map.integrateDepth(planeDepth(kCam, T2, 5.1), kCam, T2));
  v::VolumetricMap copy(map.config());
  ASSERT_TRUE(copy.fromBinary(map.toBinary(), 0.2));
  EXPECT_EQ(copy.numFrontiers(), map.numFrontiers());
  EXPECT_EQ(copy.frontierVoxels(), map.frontierVoxels());
}

TEST(VolumetricFrontiers, TwoSeparateViewsGiveTwoClusters) {
  v::VolumetricMap::Config cfg = smallConfig();
  cfg.max_cluster_extent_m = 100.0;
  cfg.min_cluster_voxels = 5;
  v::VolumetricMap map(cfg);
  const c::PinholeCamera narrow = c::PinholeCamera::fromHorizontalFov(80, 60, M_PI / 6.0);
  for (double x : {-2.0, 2.0}) {
    const c::Transform T = lookingAlongY(Eigen::Vector3d(x, 0.0, 2.0));
    ASSERT_TRUE(map.integrateDepth(planeDepth(narrow, T, 3.1), narrow, T));
  }
  std::vector<v::FrontierCluster> clusters = map.frontierClusters();
  ASSERT_EQ(clusters.size(), 2u);
  EXPECT_LT(clusters[0].centroid_W.x() * clusters[1].centroid_W.x(), 0.0);
  std::size_t total = 0;
  for (const auto& cl : clusters) total += cl.voxels_W.size();
  EXPECT_EQ(total, map.numFrontiers());

  // A small extent splits them; no cluster is wider than the limit.
  cfg.max_cluster_extent_m = 1.0;
  cfg.min_cluster_voxels = 1;
  v::VolumetricMap fine(cfg);
  ASSERT_TRUE(fine.fromBinary(map.toBinary(), 0.2));
  clusters = fine.frontierClusters();
  EXPECT_GT(clusters.size(), 4u);
  total = 0;
  for (const auto& cl : clusters) {
    total += cl.voxels_W.size();
    EXPECT_LE(cl.extent_m, 0.5 + 1e-9);
    for (const auto& p : cl.voxels_W) EXPECT_LE((p - cl.centroid_W).norm(), 1.0 + 1e-9);
  }
  EXPECT_EQ(total, fine.numFrontiers());
}

TEST(VolumetricFrontiers, ClusterNormalPointsToTheUnknown) {
  // A thin slab box cut at x = -0.4: the frontier is the right side of the frustum
  // (x = y tan 45 deg), with the unknown at +x.
  v::VolumetricMap::Config cfg = smallConfig();
  cfg.bbox.min_W = Eigen::Vector3d(-0.4, -0.4, 1.6);
  cfg.bbox.max_W = Eigen::Vector3d(8.0, 8.0, 2.4);
  cfg.max_cluster_extent_m = 100.0;
  v::VolumetricMap map(cfg);
  const c::Transform T = lookingAlongY(Eigen::Vector3d(0.0, 0.0, 2.0));
  ASSERT_TRUE(map.integrateDepth(planeDepth(kCam, T, 3.1), kCam, T));
  const std::vector<v::FrontierCluster> clusters = map.frontierClusters();
  ASSERT_EQ(clusters.size(), 1u);
  const Eigen::Vector3d n = clusters[0].normal_W;
  EXPECT_NEAR(n.norm(), 1.0, 1e-9);
  EXPECT_GT(n.x(), 0.5) << n.transpose();
  EXPECT_LT(n.y(), 0.0) << n.transpose();
}

TEST_F(WallFixture, SegmentVisibilityAndSphereCollision) {
  const Eigen::Vector3d a(0.0, 1.0, 2.0);
  EXPECT_TRUE(map.isSegmentFree(a, {0.0, 3.0, 2.0}, true));
  EXPECT_TRUE(map.isSegmentFree(a, {0.0, 3.0, 2.0}, false));
  EXPECT_FALSE(map.isSegmentFree(a, {0.0, 7.0, 2.0}, false));  // through the wall
  // The target voxel itself does not count: a wall voxel is visible from the front.
  EXPECT_TRUE(map.isSegmentFree(a, {0.0, 5.1, 2.0}, true));
  // Into the unknown outside the frustum.
  EXPECT_TRUE(map.isSegmentFree(a, {3.5, 1.0, 2.0}, false));
  EXPECT_FALSE(map.isSegmentFree(a, {3.5, 1.0, 2.0}, true));
  EXPECT_EQ(map.countVisible(a, {{0.0, 3.0, 2.0}, {0.0, 7.0, 2.0}, {0.5, 5.1, 2.0}}, true), 2u);

  EXPECT_FALSE(map.isSphereInCollision({0.0, 2.5, 2.0}, 0.5, true));
  EXPECT_TRUE(map.isSphereInCollision({0.0, 4.7, 2.0}, 0.5, false));  // touches the wall
  EXPECT_FALSE(map.isSphereInCollision({0.0, 4.3, 2.0}, 0.5, false));
  // A surface near: occupied voxel centres within the radius of the point's voxel centre.
  const Eigen::Vector3d wall = map.occupiedVoxels(true).front();
  const Eigen::Vector3d before_wall = wall - Eigen::Vector3d(0.0, 0.6, 0.0);  // 3 voxels
  EXPECT_TRUE(map.isOccupiedNear(before_wall, 0.6));
  EXPECT_FALSE(map.isOccupiedNear(before_wall, 0.45));
  EXPECT_TRUE(map.isOccupiedNear(wall, 0.0));
  EXPECT_FALSE(map.isOccupiedNear({0.0, 2.5, 2.0}, 0.6));
  EXPECT_FALSE(map.isOccupiedNear({std::nan(""), 2.5, 2.0}, 0.6));
  EXPECT_FALSE(map.isOccupiedNear(before_wall, -1.0));
  // Occupied voxels below min_z_W do not count.
  EXPECT_TRUE(map.isOccupiedNear(wall, 0.0, wall.z() - 0.1));
  EXPECT_FALSE(map.isOccupiedNear(wall, 0.6, wall.z() + 0.7));
  EXPECT_TRUE(map.isSphereInCollision({3.5, 1.0, 2.0}, 0.3, true));
  EXPECT_FALSE(map.isSphereInCollision({3.5, 1.0, 2.0}, 0.3, false));
  // Garbage in: conservative answers, no hang.
  const double nan = std::nan("");
  EXPECT_FALSE(map.isSegmentFree(a, {nan, 0.0, 0.0}, false));
  EXPECT_FALSE(map.isSegmentFree(a, {1e30, 0.0, 0.0}, false));
  EXPECT_TRUE(map.isSphereInCollision({nan, 0.0, 0.0}, 0.5, false));
  EXPECT_TRUE(map.isSphereInCollision({0.0, 2.5, 2.0}, 1e9, false));
  EXPECT_TRUE(map.isSphereInCollision({0.0, 2.5, 2.0}, -1.0, false));
  EXPECT_EQ(map.state({1e30, 0.0, 0.0}), v::VoxelState::kUnknown);
}

TEST_F(WallFixture, BinaryRoundTrip) {
  const std::string data = map.toBinary();
  ASSERT_FALSE(data.empty());
  v::VolumetricMap copy(map.config());
  std::string why;
  ASSERT_TRUE(copy.fromBinary(data, 0.2, &why)) << why;
  EXPECT_EQ(copy.numLeafNodes(), map.numLeafNodes());
  EXPECT_EQ(copy.boxCounts().free, map.boxCounts().free);
  EXPECT_EQ(copy.boxCounts().occupied, map.boxCounts().occupied);
  EXPECT_EQ(copy.numFrontiers(), map.numFrontiers());
  EXPECT_EQ(copy.occupiedVoxels(false), map.occupiedVoxels(false));
  EXPECT_EQ(copy.toBinary(), data);

  // OctoMap itself reads it (what an octomap_msgs client does with Octomap.data).
  octomap::OcTree tree(0.2);
  std::istringstream s(data);
  tree.readBinaryData(s);
  EXPECT_EQ(tree.getNumLeafNodes(), map.numLeafNodes());
  const octomap::OcTreeNode* wall = tree.search(0.0, 5.1, 2.0);
  ASSERT_NE(wall, nullptr);
  EXPECT_TRUE(tree.isNodeOccupied(wall));
  const octomap::OcTreeNode* air = tree.search(0.0, 2.5, 2.0);
  ASSERT_NE(air, nullptr);
  EXPECT_FALSE(tree.isNodeOccupied(air));
  EXPECT_EQ(tree.search(0.0, 5.7, 2.0), nullptr);
  // The map's keys are OctoMap's: at every leaf voxel of the tree (keyToCoord of its key),
  // and at points just inside its corners, the map reports the leaf's own state.
  std::size_t compared = 0;
  for (auto it = tree.begin_leafs(), end = tree.end_leafs(); it != end; ++it) {
    if (it.getDepth() != tree.getTreeDepth()) continue;  // leaves of one voxel
    const octomap::point3d c = tree.keyToCoord(it.getKey());
    const v::VoxelState expected =
        tree.isNodeOccupied(*it) ? v::VoxelState::kOccupied : v::VoxelState::kFree;
    for (double d : {0.0, -0.099, 0.099}) {
      const Eigen::Vector3d p(c.x() + d, c.y() - d, c.z() + d);
      ASSERT_EQ(tree.coordToKey(octomap::point3d(p.x(), p.y(), p.z())), it.getKey());
      if (map.config().bbox.contains(p)) {
        EXPECT_EQ(map.state(p), expected) << p.transpose();
        ++compared;
      }
    }
  }
  EXPECT_GT(compared, 100u);

  // Bad data and a wrong resolution are rejected and leave the map as it was.
  const std::size_t leaves = copy.numLeafNodes();
  EXPECT_FALSE(copy.fromBinary(data, 0.1, &why));
  EXPECT_NE(why.find("resolution"), std::string::npos) << why;
  EXPECT_FALSE(copy.fromBinary(data.substr(0, data.size() / 2), 0.2, &why));
  EXPECT_FALSE(copy.fromBinary(data + "xy", 0.2, &why));
  EXPECT_FALSE(copy.fromBinary(std::string(64, '\xff'), 0.2, &why));
  EXPECT_EQ(copy.numLeafNodes(), leaves);
  // The empty tree round-trips too.
  EXPECT_TRUE(copy.fromBinary(v::VolumetricMap(map.config()).toBinary(), 0.2, &why)) << why;
  EXPECT_EQ(copy.exploredFraction(), 0.0);
}

TEST_F(WallFixture, ReinitialisationKeepsOccupiedAndFreesInFront) {
  const std::vector<Eigen::Vector3d> occupied = map.occupiedVoxels(false);
  ASSERT_GT(occupied.size(), 100u);
  v::ReinitStats st = map.reinitialize(occupied, {T}, kCam);
  EXPECT_EQ(st.occupied_voxels, occupied.size());
  EXPECT_EQ(st.poses_used, 1u);
  EXPECT_GT(st.rays, 0u);
  EXPECT_GT(st.free_voxels, 100u);
  for (const Eigen::Vector3d& p : occupied) {
    ASSERT_EQ(map.state(p), v::VoxelState::kOccupied) << p.transpose();
  }
  EXPECT_EQ(map.state({0.0, 2.5, 2.0}), v::VoxelState::kFree);
  EXPECT_EQ(map.state({0.0, 5.7, 2.0}), v::VoxelState::kUnknown);
  EXPECT_EQ(map.state({3.5, 1.0, 2.0}), v::VoxelState::kUnknown);
  EXPECT_GT(map.numFrontiers(), 0u);

  // Shifted points (a loop-closure correction): the occupied voxels move with them.
  std::vector<Eigen::Vector3d> moved = occupied;
  for (auto& p : moved) p.y() += 0.4;
  st = map.reinitialize(moved, {T}, c::PinholeCamera());
  EXPECT_EQ(map.state({0.0, 5.5, 2.0}), v::VoxelState::kOccupied);
  EXPECT_EQ(map.state({0.0, 4.5, 2.0}), v::VoxelState::kFree);
  // Non-finite and far-away points are skipped.
  moved.push_back(Eigen::Vector3d(std::nan(""), 0.0, 0.0));
  moved.push_back(Eigen::Vector3d(1e30, 0.0, 0.0));
  st = map.reinitialize(moved, {T}, kCam);
  EXPECT_EQ(st.points_used, moved.size() - 2);
  // A non-finite pose is skipped.
  st = map.reinitialize(moved, {c::Transform(Eigen::Matrix4d::Constant(NAN))}, kCam);
  EXPECT_EQ(st.poses_used, 0u);
  EXPECT_EQ(map.state({0.0, 4.5, 2.0}), v::VoxelState::kUnknown);
}

TEST(VolumetricIntegration, FarPointsFreeUpToTheRangeWithoutHit) {
  v::VolumetricMap::Config cfg = smallConfig();
  cfg.bbox.max_W.y() = 30.0;
  cfg.max_range_m = 6.0;
  v::VolumetricMap map(cfg);
  const c::Transform T = lookingAlongY(Eigen::Vector3d(0.0, 0.0, 2.0));
  v::IntegrationStats st;
  ASSERT_TRUE(map.integrateDepth(planeDepth(kCam, T, 9.1), kCam, T, &st));
  EXPECT_EQ(st.pixels_far, st.pixels_used);
  EXPECT_EQ(map.boxCounts().occupied, 0u);
  EXPECT_EQ(map.state({0.0, 5.0, 2.0}), v::VoxelState::kFree);
  EXPECT_EQ(map.state({0.0, 7.0, 2.0}), v::VoxelState::kUnknown);
}

TEST(VolumetricIntegration, FreeRaysOfPixelsWithoutDepthOnlyWhenEnabled) {
  v::VolumetricMap::Config cfg = smallConfig();
  const c::Transform T = lookingAlongY(Eigen::Vector3d(0.0, 0.0, 2.0));
  cv::Mat depth = planeDepth(kCam, T, 5.1);
  depth.colRange(0, 80).setTo(std::numeric_limits<float>::quiet_NaN());  // left half: none
  v::VolumetricMap off(cfg);
  ASSERT_TRUE(off.integrateDepth(depth, kCam, T));
  EXPECT_EQ(off.state({-1.5, 2.0, 2.0}), v::VoxelState::kUnknown);
  cfg.free_no_depth_range_m = 3.0;
  v::VolumetricMap on(cfg);
  ASSERT_TRUE(on.integrateDepth(depth, kCam, T));
  EXPECT_EQ(on.state({-1.5, 2.0, 2.0}), v::VoxelState::kFree);
  EXPECT_EQ(on.state({-1.5, 4.0, 2.0}), v::VoxelState::kUnknown);  // beyond 3 m
}

// MVS depth of a textured wall: depth only on every 8th pixel in x and y (texture spots).
TEST(VolumetricIntegration, FillFreesTheRaysBetweenSparseDepthUpToTheNearestNeighbour) {
  v::VolumetricMap::Config cfg = smallConfig();
  const c::Transform T = lookingAlongY(Eigen::Vector3d(0.0, 0.0, 2.0));
  const cv::Mat dense = planeDepth(kCam, T, 5.1);
  cv::Mat sparse(dense.size(), CV_32FC1, cv::Scalar(std::numeric_limits<float>::quiet_NaN()));
  for (int y = 0; y < dense.rows; y += 8) {
    for (int x = 0; x < dense.cols; x += 8) sparse.at<float>(y, x) = dense.at<float>(y, x);
  }
  v::VolumetricMap off(cfg);
  ASSERT_TRUE(off.integrateDepth(sparse, kCam, T));
  cfg.free_fill_radius_deg = 8.0 / 80.0 * 180.0 / M_PI;  // 8 px of kCam
  cfg.free_fill_margin_m = 0.5;
  v::VolumetricMap on(cfg);
  v::IntegrationStats st;
  ASSERT_TRUE(on.integrateDepth(sparse, kCam, T, &st));
  EXPECT_GT(st.pixels_filled, 0u);
  EXPECT_EQ(st.pixels_filled + st.pixels_used, static_cast<std::size_t>(dense.total()));
  // The slab 3.5-4.5 m ahead, within the view: gaps without fill, all free with it.
  const v::BoundingBox slab{Eigen::Vector3d(-1.0, 3.5, 1.0), Eigen::Vector3d(1.0, 4.5, 3.0)};
  EXPECT_GT(off.countInBox(slab).unknown, 0u);
  EXPECT_EQ(on.countInBox(slab).unknown, 0u);
  EXPECT_EQ(on.countInBox(slab).occupied, 0u);
  // The fill stops short of the wall: the wall's voxels stay as the depth left them.
  for (double x = -1.0; x <= 1.0; x += 0.2) {
    for (double z = 1.0; z <= 3.0; z += 0.2) {
      EXPECT_NE(on.state({x, 5.1, z}), v::VoxelState::kFree) << x << " " << z;
    }
  }
}

// A weakly textured box 3 m ahead of a textured wall: only its outline (2 px) converged.
// The rays of its pixels stop short of it; none frees its face.
TEST(VolumetricIntegration, FillNeverFreesAnUntexturedObstacleWhoseOutlineHasDepth) {
  v::VolumetricMap::Config cfg = smallConfig();
  cfg.free_fill_radius_deg = 8.0 / 80.0 * 180.0 / M_PI;  // 8 px of kCam
  cfg.free_fill_margin_m = 0.5;
  const c::Transform T = lookingAlongY(Eigen::Vector3d(0.0, 0.0, 2.0));
  cv::Mat depth = planeDepth(kCam, T, 5.1);
  const cv::Mat box = planeDepth(kCam, T, 3.1);
  const cv::Rect face(50, 30, 60, 60);  // x and z within +-1.16 m of the view axis
  box(face).copyTo(depth(face));
  const cv::Rect inside(face.x + 2, face.y + 2, face.width - 4, face.height - 4);
  depth(inside).setTo(std::numeric_limits<float>::quiet_NaN());
  v::VolumetricMap map(cfg);
  v::IntegrationStats st;
  ASSERT_TRUE(map.integrateDepth(depth, kCam, T, &st));
  EXPECT_GT(st.pixels_filled, 0u);
  for (double x = -0.9; x <= 0.9; x += 0.1) {
    for (double z = 1.1; z <= 2.9; z += 0.1) {
      EXPECT_NE(map.state({x, 3.1, z}), v::VoxelState::kFree) << x << " " << z;
    }
  }
  // Within the window of the outline the fill did free the rays in front of the box.
  cfg.free_fill_radius_deg = 0.0;
  v::VolumetricMap no_fill(cfg);
  ASSERT_TRUE(no_fill.integrateDepth(depth, kCam, T));
  const v::BoundingBox front{Eigen::Vector3d(-1.1, 1.4, 0.9), Eigen::Vector3d(1.1, 2.6, 3.1)};
  EXPECT_GT(map.countInBox(front).free, no_fill.countInBox(front).free + 20);
}

// The sky above a wall (no depth, nor any within the window) is freed up to the wall's
// depth below it with free_fill_below; the window alone leaves it unknown.
TEST(VolumetricIntegration, FillBelowFreesTheSkyUpToTheDepthBelowIt) {
  v::VolumetricMap::Config cfg = smallConfig();
  cfg.free_fill_radius_deg = 8.0 / 80.0 * 180.0 / M_PI;  // 8 px of kCam
  cfg.free_fill_margin_m = 0.5;
  const c::Transform T = lookingAlongY(Eigen::Vector3d(0.0, 0.0, 2.0));
  cv::Mat depth = planeDepth(kCam, T, 5.1);
  depth.rowRange(0, 60).setTo(std::numeric_limits<float>::quiet_NaN());  // above z = 2: sky
  for (const bool below : {false, true}) {
    cfg.free_fill_below = below;
    v::VolumetricMap map(cfg);
    ASSERT_TRUE(map.integrateDepth(depth, kCam, T));
    // Row 25 of the image, 3 m ahead and 1.3 m above the camera.
    EXPECT_EQ(map.state({0.0, 3.0, 3.3}), below ? v::VoxelState::kFree : v::VoxelState::kUnknown);
    EXPECT_EQ(map.state({0.0, 4.9, 3.5}), v::VoxelState::kUnknown);  // beyond 5.1 - 0.5 m
  }
}

// Only rising rays are freed below: with depth only in the bottom rows, the rays between
// the horizon (row 60 of the level camera) and those rows go down to what lies there and
// stay unknown, while those above the horizon are freed up to it.
TEST(VolumetricIntegration, FillBelowFreesOnlyRisingRays) {
  v::VolumetricMap::Config cfg = smallConfig();
  cfg.free_fill_radius_deg = 8.0 / 80.0 * 180.0 / M_PI;
  cfg.free_fill_margin_m = 0.5;
  const c::Transform T = lookingAlongY(Eigen::Vector3d(0.0, 0.0, 2.0));
  cv::Mat depth = planeDepth(kCam, T, 5.1);
  depth.rowRange(0, 100).setTo(std::numeric_limits<float>::quiet_NaN());
  v::VolumetricMap map(cfg);
  ASSERT_TRUE(map.integrateDepth(depth, kCam, T));
  EXPECT_EQ(map.state({0.0, 3.0, 3.3}), v::VoxelState::kFree);      // row 25, rising
  EXPECT_EQ(map.state({0.0, 3.0, 1.25}), v::VoxelState::kUnknown);  // row 80, falling
}

// A weakly textured overhang 3.1 m ahead covers the sky down to row 40, only its lower
// outline (2 rows) with depth: the sky rays above it stop short of its face.
TEST(VolumetricIntegration, FillBelowStopsAtTheLowerOutlineOfWhatCoversTheSky) {
  v::VolumetricMap::Config cfg = smallConfig();
  cfg.free_fill_radius_deg = 8.0 / 80.0 * 180.0 / M_PI;
  cfg.free_fill_margin_m = 0.5;
  const c::Transform T = lookingAlongY(Eigen::Vector3d(0.0, 0.0, 2.0));
  cv::Mat depth = planeDepth(kCam, T, 5.1);
  depth.rowRange(0, 60).setTo(std::numeric_limits<float>::quiet_NaN());
  const cv::Mat overhang = planeDepth(kCam, T, 3.1);
  const cv::Rect outline(50, 39, 60, 2);  // x within +-1.16 m of the view axis
  overhang(outline).copyTo(depth(outline));
  v::VolumetricMap map(cfg);
  ASSERT_TRUE(map.integrateDepth(depth, kCam, T));
  for (double x = -0.9; x <= 0.9; x += 0.1) {
    for (double z = 2.9; z <= 3.9; z += 0.1) {
      EXPECT_NE(map.state({x, 3.1, z}), v::VoxelState::kFree) << x << " " << z;
    }
  }
  EXPECT_EQ(map.state({0.0, 2.2, 3.0}), v::VoxelState::kFree);  // in front of it
}

// MVS outliers behind a wall that earlier depth maps confirmed: the rays stop at the wall.
TEST(VolumetricIntegration, ConfirmedSurfaceBlocksTheRaysOfDepthsFarBehindIt) {
  const c::Transform T = lookingAlongY(Eigen::Vector3d(0.0, 0.0, 2.0));
  const cv::Mat wall = planeDepth(kCam, T, 5.1);
  const cv::Mat behind = planeDepth(kCam, T, 7.5);  // the wall's pixels 2.4 m too far
  v::VolumetricMap::Config cfg = smallConfig();
  v::VolumetricMap plain(cfg);
  cfg.ray_block_probability = 0.9;
  cfg.ray_block_margin_m = 1.0;
  v::VolumetricMap blocking(cfg);
  for (v::VolumetricMap* m : {&plain, &blocking}) {
    for (int i = 0; i < 3; ++i) ASSERT_TRUE(m->integrateDepth(wall, kCam, T));  // P 0.93
  }
  v::IntegrationStats st;
  ASSERT_TRUE(blocking.integrateDepth(behind, kCam, T, &st));
  // Blocking needs the confirmation, kept for box voxels only: the rays through the wall
  // inside the box stop (the view also covers wall outside the box).
  EXPECT_GT(st.rays_blocked, st.rays / 3);
  EXPECT_EQ(st.occupied_updates + st.rays_blocked, st.rays);
  ASSERT_TRUE(plain.integrateDepth(behind, kCam, T));
  const v::BoundingBox back{Eigen::Vector3d(-1.0, 5.5, 1.0), Eigen::Vector3d(1.0, 7.0, 3.0)};
  EXPECT_EQ(blocking.countInBox(back).free, 0u);
  EXPECT_EQ(blocking.countInBox(back).occupied, 0u);
  EXPECT_EQ(blocking.state({0.1, 5.1, 2.1}), v::VoxelState::kOccupied);
  EXPECT_EQ(blocking.state({0.1, 7.5, 2.1}), v::VoxelState::kUnknown);
  // OctoMap's rule frees the space behind the wall and hits the outliers.
  EXPECT_GT(plain.countInBox(back).free, 0u);
  EXPECT_EQ(plain.state({0.1, 7.5, 2.1}), v::VoxelState::kOccupied);
}

TEST(VolumetricIntegration, RaysPassConfirmedVoxelsNearTheirEndAndUnconfirmedOnes) {
  const c::Transform T = lookingAlongY(Eigen::Vector3d(0.0, 0.0, 2.0));
  v::VolumetricMap::Config cfg = smallConfig();
  cfg.ray_block_probability = 0.9;
  cfg.ray_block_margin_m = 1.0;
  // Hit once (P 0.7): not confirmed, a depth behind it still frees it.
  v::VolumetricMap once(cfg);
  ASSERT_TRUE(once.integrateDepth(planeDepth(kCam, T, 5.1), kCam, T));
  v::IntegrationStats st;
  ASSERT_TRUE(once.integrateDepth(planeDepth(kCam, T, 7.5), kCam, T, &st));
  EXPECT_EQ(st.rays_blocked, 0u);
  EXPECT_EQ(once.state({0.1, 6.5, 2.1}), v::VoxelState::kFree);
  // Confirmed, but the new depth is only 0.6 m behind (within the margin): passes.
  v::VolumetricMap near(cfg);
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(near.integrateDepth(planeDepth(kCam, T, 5.1), kCam, T));
  ASSERT_TRUE(near.integrateDepth(planeDepth(kCam, T, 5.7), kCam, T, &st));
  EXPECT_EQ(st.rays_blocked, 0u);
  EXPECT_EQ(near.state({0.1, 5.7, 2.1}), v::VoxelState::kOccupied);
  // The confirmation survives a round trip through the grid rebuild (binary data).
  v::VolumetricMap copy(cfg);
  ASSERT_TRUE(copy.fromBinary(near.toBinary(), cfg.resolution_m));
  ASSERT_TRUE(copy.integrateDepth(planeDepth(kCam, T, 7.5), kCam, T, &st));
  EXPECT_GT(st.rays_blocked, 0u);
}

// A wrong depth next to the camera: the vehicle is there, so its body stays free.
TEST(VolumetricIntegration, TheVehiclesBodyIsFreeWhateverTheDepthSays) {
  const c::Transform T = lookingAlongY(Eigen::Vector3d(0.1, 0.1, 2.1));
  v::VolumetricMap::Config cfg = smallConfig();
  const cv::Mat close(kCam.height(), kCam.width(), CV_32FC1, cv::Scalar(0.15));
  v::VolumetricMap plain(cfg);
  ASSERT_TRUE(plain.integrateDepth(close, kCam, T));
  EXPECT_EQ(plain.state({0.1, 0.3, 2.1}), v::VoxelState::kOccupied);
  cfg.body_radius_m = 0.3;
  v::VolumetricMap body(cfg);
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(body.integrateDepth(close, kCam, T));
  EXPECT_EQ(body.state({0.1, 0.1, 2.1}), v::VoxelState::kFree);
  EXPECT_EQ(body.state({0.1, 0.3, 2.1}), v::VoxelState::kFree);
  EXPECT_FALSE(body.isSphereInCollision({0.1, 0.1, 2.1}, 0.1, true));
  cfg.body_radius_m = -0.1;
  std::string why;
  EXPECT_FALSE(cfg.isValid(&why));
  EXPECT_NE(why.find("body_radius_m"), std::string::npos) << why;
}

TEST(VolumetricIntegration, BadInputIsRejectedWithAReason) {
  v::VolumetricMap map(smallConfig());
  const c::Transform T = lookingAlongY(Eigen::Vector3d(0.0, 0.0, 2.0));
  const cv::Mat good = planeDepth(kCam, T, 5.1);
  std::string why;
  EXPECT_FALSE(map.integrateDepth(cv::Mat(), kCam, T, nullptr, &why));
  EXPECT_NE(why.find("empty"), std::string::npos) << why;
  EXPECT_FALSE(
      map.integrateDepth(cv::Mat(60, 80, CV_32FC1, cv::Scalar(3.0)), kCam, T, nullptr, &why));
  EXPECT_NE(why.find("80x60"), std::string::npos) << why;
  cv::Mat as_double;
  good.convertTo(as_double, CV_64F);
  EXPECT_FALSE(map.integrateDepth(as_double, kCam, T, nullptr, &why));
  EXPECT_NE(why.find("32FC1"), std::string::npos) << why;
  c::Transform bad = T;
  bad.translation().x() = std::nan("");
  EXPECT_FALSE(map.integrateDepth(good, kCam, bad, nullptr, &why));
  EXPECT_NE(why.find("pose"), std::string::npos) << why;
  bad = T;
  bad.translation().x() = 1e7;
  EXPECT_FALSE(map.integrateDepth(good, kCam, bad, nullptr, &why));
  EXPECT_NE(why.find("too far"), std::string::npos) << why;
  EXPECT_FALSE(map.integrateDepth(good, c::PinholeCamera(), T, nullptr, &why));
  EXPECT_NE(why.find("camera"), std::string::npos) << why;
  const cv::Mat nan(kCam.height(), kCam.width(), CV_32FC1,
                    cv::Scalar(std::numeric_limits<float>::quiet_NaN()));
  EXPECT_FALSE(map.integrateDepth(nan, kCam, T, nullptr, &why));
  EXPECT_NE(why.find("no valid depth"), std::string::npos) << why;
  const cv::Mat inf(kCam.height(), kCam.width(), CV_32FC1,
                    cv::Scalar(std::numeric_limits<float>::infinity()));
  EXPECT_FALSE(map.integrateDepth(inf, kCam, T, nullptr, &why));
  EXPECT_EQ(map.exploredFraction(), 0.0);  // untouched by all of the above
  // Single infinite / negative pixels are skipped and counted.
  cv::Mat some = good.clone();
  some.at<float>(10, 10) = std::numeric_limits<float>::infinity();
  some.at<float>(20, 20) = -1.0f;
  v::IntegrationStats st;
  EXPECT_TRUE(map.integrateDepth(some, kCam, T, &st, &why)) << why;
  EXPECT_EQ(st.pixels_invalid, 2u);
  EXPECT_EQ(map.state({0.0, 5.1, 2.0}), v::VoxelState::kOccupied);
}

TEST(VolumetricIntegration, VoxelsOutsideTheBoxLiveInTheOctree) {
  v::VolumetricMap::Config cfg = smallConfig();
  cfg.bbox.min_W = Eigen::Vector3d(-1.0, 1.5, 1.0);  // all inside the frustum
  cfg.bbox.max_W = Eigen::Vector3d(1.0, 3.0, 3.0);
  v::VolumetricMap map(cfg);
  const c::Transform T = lookingAlongY(Eigen::Vector3d(0.0, 0.0, 2.0));
  ASSERT_TRUE(map.integrateDepth(planeDepth(kCam, T, 5.1), kCam, T));
  // The wall and the free space beyond the box are mapped all the same.
  EXPECT_EQ(map.state({0.0, 5.1, 2.0}), v::VoxelState::kOccupied);
  EXPECT_EQ(map.state({2.0, 4.0, 2.0}), v::VoxelState::kFree);
  EXPECT_EQ(map.state({0.0, 5.7, 2.0}), v::VoxelState::kUnknown);
  EXPECT_EQ(map.boxCounts().occupied, 0u);
  // A box query across the exploration box's edge counts both parts (voxel centres x in
  // -0.5..0.3, y in 2.1..5.1, z in 1.5..2.3).
  v::BoundingBox across;
  across.min_W = Eigen::Vector3d(-0.55, 2.0, 1.45);
  across.max_W = Eigen::Vector3d(0.45, 5.2, 2.35);
  const v::StateCounts n = map.countInBox(across);
  EXPECT_EQ(n.total(), 5u * 16u * 5u);
  EXPECT_EQ(n.occupied, 5u * 5u);  // the wall layer y in [5.0, 5.2)
  EXPECT_EQ(n.unknown, 0u);
  EXPECT_FALSE(map.isSegmentFree({0.0, 1.0, 2.0}, {0.0, 6.0, 2.0}, false));
  EXPECT_TRUE(map.isSphereInCollision({0.0, 4.8, 2.0}, 0.3, false));
  // Frontiers only inside the box; the box faces are not frontiers.
  for (const Eigen::Vector3d& p : map.frontierVoxels()) EXPECT_TRUE(cfg.bbox.contains(p));
  EXPECT_EQ(map.numFrontiers(), 0u);  // the box is inside the frustum: all free
  EXPECT_EQ(map.exploredFraction(), 1.0);
}

TEST(VolumetricCheckpoint, RestoresTheProbabilitiesTheConfirmationsAndTheFrontiers) {
  v::VolumetricMap::Config cfg = smallConfig();
  cfg.ray_block_probability = 0.8;
  const c::Transform T = lookingAlongY(Eigen::Vector3d(0.0, 0.0, 2.0));
  v::VolumetricMap map(cfg);
  for (int i = 0; i < 2; ++i) ASSERT_TRUE(map.integrateDepth(planeDepth(kCam, T, 5.1), kCam, T));
  const std::string path = ::testing::TempDir() + "/octomap.ot";
  std::string why;
  ASSERT_TRUE(map.writeCheckpoint(path, &why)) << why;
  v::VolumetricMap restored(cfg);
  ASSERT_TRUE(restored.readCheckpoint(path, &why)) << why;
  EXPECT_EQ(restored.boxCounts().free, map.boxCounts().free);
  EXPECT_EQ(restored.boxCounts().occupied, map.boxCounts().occupied);
  EXPECT_EQ(restored.numFrontiers(), map.numFrontiers());
  // The wall is confirmed (two hits) in both: the rays of depths behind it stop there.
  const cv::Mat behind = planeDepth(kCam, T, 7.5);
  v::IntegrationStats sa, sb;
  ASSERT_TRUE(map.integrateDepth(behind, kCam, T, &sa));
  ASSERT_TRUE(restored.integrateDepth(behind, kCam, T, &sb));
  EXPECT_GT(sb.rays_blocked, 0u);
  EXPECT_EQ(sa.rays_blocked, sb.rays_blocked);
  EXPECT_EQ(restored.boxCounts().free, map.boxCounts().free);
  // Another resolution or a file that is not a full octree: refused, the map unchanged.
  v::VolumetricMap::Config fine = cfg;
  fine.resolution_m = 0.1;
  v::VolumetricMap other(fine);
  EXPECT_FALSE(other.readCheckpoint(path, &why));
  EXPECT_NE(why.find("resolution"), std::string::npos) << why;
  ASSERT_TRUE(map.writeFile(::testing::TempDir() + "/map.bt", &why));
  EXPECT_FALSE(restored.readCheckpoint(::testing::TempDir() + "/map.bt", &why));
  EXPECT_FALSE(restored.readCheckpoint(::testing::TempDir() + "/none.ot", &why));
  EXPECT_EQ(restored.boxCounts().free, map.boxCounts().free);
}
