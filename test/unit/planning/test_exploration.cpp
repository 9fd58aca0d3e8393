// Unit tests of the exploring half of the paper's planner on synthetic box worlds: view
// sampling, the GTSP tour, collision-free paths and the online loop.
#include <cmath>
#include <limits>

#include <gtest/gtest.h>

#include "active_mvs/planning/exploration_planner.h"
#include "box_world.h"

namespace active_mvs {
namespace planning {
namespace {

using test::BoxWorld;

ExplorationPlanner::Config smallConfig() {
  ExplorationPlanner::Config c;
  c.sampling.camera = test::smallViewCamera();
  c.sampling.clearance.radius_m = 0.6;
  c.sampling.clearance.min_altitude_m = 0.8;
  c.sampling.min_distance_m = 1.5;
  c.sampling.max_distance_m = 5.0;
  c.paths.clearance = c.sampling.clearance;
  c.paths.planning_time_s = 0.2;
  c.min_cluster_voxels = 10;
  return c;
}

// A map of the block world after looking around once from the start.
struct BlockFixture : ::testing::Test {
  BlockFixture() : world(test::blockWorld()), map(test::blockMapConfig()), config(smallConfig()) {
    test::lookAround(world, config.sampling.camera, start.p_W, &map);
  }
  BoxWorld world;
  volumetric::VolumetricMap map;
  ExplorationPlanner::Config config;
  ViewPose start{Eigen::Vector3d(0, -6, 1.5), M_PI / 2};
};

TEST(ViewPose, TravelTimeUsesTheYawScale) {
  MotionLimits limits;
  const ViewPose a{Eigen::Vector3d::Zero(), 0.0};
  // 3 m straight: 6 s at 0.5 m/s.
  EXPECT_NEAR(travelTime(a, {Eigen::Vector3d(3, 0, 0), 0.0}, limits), 6.0, 1e-12);
  // A 90 degree turn on the spot: k pi / 2 = 3.14 m of flight, 2 pi s (= pi/2 / 0.25 rad/s).
  EXPECT_NEAR(travelTime(a, {Eigen::Vector3d::Zero(), M_PI / 2}, limits), 2.0 * M_PI, 1e-12);
  // The shorter way round.
  EXPECT_NEAR(travelTime({Eigen::Vector3d::Zero(), 3.0}, {Eigen::Vector3d::Zero(), -3.0}, limits),
              (2.0 * M_PI - 6.0) / 0.25, 1e-9);
  EXPECT_NEAR(angleDifference(0.1, 2 * M_PI), 0.1, 1e-12);
}

TEST(ViewPose, LookAroundPolygonFliesEachSideSidewaysLookingOutward) {
  const Eigen::Vector3d c(1, 2, 3);
  const auto w = lookAroundPolygon(c, 0.3, 2.0, 4);
  ASSERT_EQ(w.size(), 10u);  // centre, two corners per side, centre
  EXPECT_EQ(w.front().p_W, c);
  EXPECT_EQ(w.back().p_W, c);
  EXPECT_NEAR(w.back().yaw_rad - w.front().yaw_rad, 2.0 * M_PI, 1e-12);
  for (int k = 0; k < 4; ++k) {
    const ViewPose& a = w[1 + 2 * k];
    const ViewPose& b = w[2 + 2 * k];
    EXPECT_NEAR((a.p_W - c).norm(), 2.0, 1e-12);  // corners on the circle
    EXPECT_NEAR((a.p_W - c).z(), 0.0, 1e-12);
    EXPECT_NEAR((b.p_W - a.p_W).norm(), 2.0 * 2.0 * std::sin(M_PI / 4), 1e-12);
    // One heading along the side, the side's outward normal: the move is across the view.
    EXPECT_EQ(a.yaw_rad, b.yaw_rad);
    EXPECT_NEAR(a.yaw_rad, 0.3 + k * M_PI / 2, 1e-12);
    const Eigen::Vector3d heading(std::cos(a.yaw_rad), std::sin(a.yaw_rad), 0.0);
    EXPECT_NEAR((b.p_W - a.p_W).dot(heading), 0.0, 1e-9);
    EXPECT_GT((0.5 * (a.p_W + b.p_W) - c).dot(heading), 0.0);  // the side faces outward
    // Consecutive sides meet at a corner (a turn on the spot there).
    if (k > 0) {
      EXPECT_NEAR((a.p_W - w[2 * k].p_W).norm(), 0.0, 1e-12);
    }
  }
  // Radius 0: a turn on the spot.
  for (const ViewPose& v : lookAroundPolygon(c, 0.0, 0.0, 4)) EXPECT_EQ(v.p_W, c);
}

TEST_F(BlockFixture, SampledViewsSeeTheirClusterFromFreeSpace) {
  ViewSampler sampler(config.sampling);
  const auto clusters = map.frontierClusters();
  ASSERT_FALSE(clusters.empty());
  std::size_t views_total = 0;
  for (std::size_t i = 0; i < clusters.size(); ++i) {
    const auto views = sampler.sample(map, clusters[i], 17 + i);
    for (const ClusterView& v : views) {
      ++views_total;
      EXPECT_TRUE(config.sampling.clearance.isFree(map, v.q.p_W));
      EXPECT_FALSE(world.inside(v.q.p_W, 0.5));
      // Re-count over all voxels of the cluster: a real share of it is seen.
      const std::size_t seen = countSeen(map, config.sampling.camera, v.q, clusters[i].voxels_W);
      EXPECT_GT(static_cast<double>(seen), 0.15 * clusters[i].voxels_W.size());
      EXPECT_GT(v.seen_fraction, config.sampling.min_seen_fraction);
    }
    // Deterministic for a seed.
    const auto again = sampler.sample(map, clusters[i], 17 + i);
    ASSERT_EQ(again.size(), views.size());
    for (std::size_t k = 0; k < views.size(); ++k) EXPECT_EQ(again[k].q.p_W, views[k].q.p_W);
  }
  EXPECT_GT(views_total, 0u);
}

TEST(ViewSampler, AClusterWithItsUnknownBelowIsSeenFromAbove) {
  // The block's top (z = 3) known from rings at 1.5 m and 4.5 m; a frontier cluster on it
  // whose unknown lies below (the roof seen from beside), and one on its east wall.
  const BoxWorld world = test::blockWorld();
  volumetric::VolumetricMap map(test::blockMapConfig());
  const ViewCamera camera = test::smallViewCamera();
  for (int k = 0; k < 12; ++k) {
    const double a = 2.0 * M_PI * k / 12;
    for (double z : {1.5, 4.5})
      test::lookAround(world, camera, Eigen::Vector3d(6.0 * std::cos(a), 6.0 * std::sin(a), z),
                       &map, 4);
  }
  ExplorationPlanner::Config config = smallConfig();
  config.sampling.candidates_per_cluster = 200;
  config.sampling.max_views_per_cluster = 200;
  config.sampling.min_distance_m = 3.5;  // 3.5-5 m away: at +-3 m many would see it grazing
  volumetric::FrontierCluster roof;
  for (double x = -1.0; x <= 1.0; x += 0.2)
    for (double y = -0.8; y <= 0.8; y += 0.2) roof.voxels_W.emplace_back(x, y, 3.1);
  roof.centroid_W = Eigen::Vector3d(0, 0, 3.1);
  roof.normal_W = Eigen::Vector3d(0, 0, -1);
  const double half_vfov = std::atan(0.5 * camera.camera.height() / camera.camera.fy());
  const double lowest = camera.pitch_down_rad + 0.8 * half_vfov;
  auto depression = [](const ClusterView& v, const Eigen::Vector3d& c) {
    return std::atan2(v.q.p_W.z() - c.z(), (v.q.p_W - c).head<2>().norm());
  };
  const auto views = ViewSampler(config.sampling).sample(map, roof, 3);
  ASSERT_FALSE(views.empty());
  for (const ClusterView& v : views) {
    EXPECT_GE(depression(v, roof.centroid_W), config.sampling.look_down_min_rad - 1e-9);
    EXPECT_LE(depression(v, roof.centroid_W), lowest + 1e-9);
  }
  // Off: the roof's views within the height spread, and fewer of the candidates see it.
  ViewSampler::Config off = config.sampling;
  off.look_down_min_rad = 0.0;
  const auto off_views = ViewSampler(off).sample(map, roof, 3);
  for (const ClusterView& v : off_views)
    EXPECT_LE(std::abs(v.q.p_W.z() - roof.centroid_W.z()), off.height_spread_m + 1e-9);
  EXPECT_GT(views.size(), 2 * off_views.size());
  // A wall's cluster (its unknown beside it) keeps the height spread.
  volumetric::FrontierCluster wall;
  for (double y = -1.0; y <= 1.0; y += 0.2)
    for (double z = 1.0; z <= 2.6; z += 0.2) wall.voxels_W.emplace_back(2.1, y, z);
  wall.centroid_W = Eigen::Vector3d(2.1, 0, 1.8);
  wall.normal_W = Eigen::Vector3d(-1, 0, 0);
  const auto wall_views = ViewSampler(config.sampling).sample(map, wall, 3);
  ASSERT_FALSE(wall_views.empty());
  for (const ClusterView& v : wall_views)
    EXPECT_LE(std::abs(v.q.p_W.z() - wall.centroid_W.z()), config.sampling.height_spread_m + 1e-9);
}

TEST_F(BlockFixture, NearerViewsOnlyWhenNoClusterHasOneAtTheWorkingDistance) {
  const auto clusters = map.frontierClusters();
  ASSERT_FALSE(clusters.empty());
  // A working distance beyond the box: no view there; nearer (1.5 .. 40 m) there are.
  ExplorationPlanner::Config far = config;
  far.sampling.min_distance_m = 40.0;
  far.sampling.max_distance_m = 50.0;
  far.sampling.near_distance_m = 40.0;  // no nearer views
  for (std::size_t i = 0; i < clusters.size(); ++i)
    EXPECT_TRUE(ViewSampler(far.sampling).sample(map, clusters[i], 5 + i).empty());
  EXPECT_EQ(ExplorationPlanner(far).planGlobal(map, start, 0.0).status, GlobalPlanStatus::kNoView);
  far.sampling.near_distance_m = 1.5;
  std::size_t near_views = 0;
  for (std::size_t i = 0; i < clusters.size(); ++i) {
    for (const ClusterView& v :
         ViewSampler(far.sampling).sample(map, clusters[i], 5 + i, nullptr, nullptr, true)) {
      ++near_views;
      const double d = (v.q.p_W - clusters[i].centroid_W).head<2>().norm();
      EXPECT_GE(d, 1.5 - 1e-9);
      EXPECT_LE(d, 40.0 + 1e-9);
    }
  }
  EXPECT_GT(near_views, 0u);
  // The planner falls back to them, and counts both rounds of candidates.
  const GlobalPlan plan = ExplorationPlanner(far).planGlobal(map, start, 0.0);
  EXPECT_EQ(plan.status, GlobalPlanStatus::kPlanned) << plan.message;
  std::size_t clusters_with_views = 0;
  for (const auto& v : plan.views) clusters_with_views += v.empty() ? 0 : 1;
  EXPECT_GT(clusters_with_views, 0u);
  EXPECT_EQ(
      plan.sampling.candidates,
      2 * plan.clusters.size() * static_cast<std::size_t>(far.sampling.candidates_per_cluster));
  // While some cluster has a view at the working distance, no cluster gets nearer ones: the
  // plan is the one without nearer views.
  ExplorationPlanner::Config usual = config, only_far = config;
  usual.sampling.near_distance_m = 0.5;
  only_far.sampling.near_distance_m = only_far.sampling.min_distance_m;
  const GlobalPlan a = ExplorationPlanner(usual).planGlobal(map, start, 0.0);
  const GlobalPlan b = ExplorationPlanner(only_far).planGlobal(map, start, 0.0);
  ASSERT_EQ(a.status, GlobalPlanStatus::kPlanned) << a.message;
  ASSERT_EQ(a.views.size(), b.views.size());
  for (std::size_t i = 0; i < a.views.size(); ++i) {
    ASSERT_EQ(a.views[i].size(), b.views[i].size());
    for (std::size_t k = 0; k < a.views[i].size(); ++k)
      EXPECT_EQ(a.views[i][k].q.p_W, b.views[i][k].q.p_W);
  }
}

TEST_F(BlockFixture, ViewsAreRankedByWhatTheySeeOfTheWholeFrontier) {
  const auto clusters = map.frontierClusters();
  ASSERT_GE(clusters.size(), 2u);
  // The gain sample: every frontier voxel of the map.
  std::vector<Eigen::Vector3d> frontier;
  for (const auto& c : clusters) frontier.insert(frontier.end(), c.voxels_W.begin(), c.voxels_W.end());
  ViewSampler::Config all_config = config.sampling;
  all_config.max_views_per_cluster = 1000;  // every feasible view
  ViewSampler all(all_config), kept(config.sampling);
  int ranked_clusters = 0;
  for (std::size_t i = 0; i < clusters.size(); ++i) {
    const auto every = all.sample(map, clusters[i], 5 + i, nullptr, &frontier);
    const auto best = kept.sample(map, clusters[i], 5 + i, nullptr, &frontier);
    ASSERT_EQ(best.size(), std::min<std::size_t>(every.size(), config.sampling.max_views_per_cluster));
    if (every.size() <= best.size()) continue;
    ++ranked_clusters;
    // The gain is the count of the sample seen, and the kept views are the best by it.
    std::size_t worst_kept = std::numeric_limits<std::size_t>::max();
    for (const ClusterView& v : best) {
      EXPECT_EQ(v.gain, countSeen(map, config.sampling.camera, v.q, frontier));
      worst_kept = std::min(worst_kept, v.gain);
    }
    for (std::size_t k = best.size(); k < every.size(); ++k) EXPECT_LE(every[k].gain, worst_kept);
    for (std::size_t k = 1; k < best.size(); ++k) EXPECT_GE(best[k - 1].gain, best[k].gain);
    // Without the sample: no gain, ranked by the own cluster's share.
    const auto plain = kept.sample(map, clusters[i], 5 + i);
    for (std::size_t k = 0; k < plain.size(); ++k) {
      EXPECT_EQ(plain[k].gain, 0u);
      if (k > 0) {
        EXPECT_GE(plain[k - 1].seen_fraction, plain[k].seen_fraction);
      }
    }
    EXPECT_GE(best.front().gain, countSeen(map, config.sampling.camera, plain.front().q, frontier));
  }
  EXPECT_GT(ranked_clusters, 0);
}

TEST_F(BlockFixture, ViewsOfAClusterBehindAWallAreRejected) {
  // A hand-made cluster inside unknown space behind the block (y > 1.5): no free view can see
  // it without looking through unknown or occupied space.
  volumetric::FrontierCluster hidden;
  for (double x = -1.0; x <= 1.0; x += 0.2) hidden.voxels_W.emplace_back(x, 2.5, 1.5);
  hidden.centroid_W = Eigen::Vector3d(0, 2.5, 1.5);
  hidden.normal_W = Eigen::Vector3d(0, 1, 0);
  ViewSampler sampler(config.sampling);
  for (const ClusterView& v : sampler.sample(map, hidden, 3)) {
    EXPECT_LE(v.seen_fraction, config.sampling.min_seen_fraction);  // never returned
  }
  SamplingStats stats;
  EXPECT_TRUE(sampler.sample(map, hidden, 3, &stats).empty());
  // Every candidate is accounted for: without clearance, or seeing too little.
  EXPECT_EQ(stats.candidates, static_cast<std::size_t>(config.sampling.candidates_per_cluster));
  EXPECT_EQ(stats.not_free + stats.too_little_seen, stats.candidates);
  EXPECT_GT(stats.too_little_seen, 0u);
}

TEST_F(BlockFixture, TourStartsAtTheCurrentConfigurationAndPathIsFree) {
  ExplorationPlanner planner(config);
  const GlobalPlan plan = planner.planGlobal(map, start, 0.0);
  ASSERT_EQ(plan.status, GlobalPlanStatus::kPlanned) << plan.message;
  ASSERT_GE(plan.tour.size(), 2u);
  EXPECT_EQ(plan.tour.front().p_W, start.p_W);
  EXPECT_EQ(plan.q_nbv.p_W, plan.tour[1].p_W);
  ASSERT_GE(plan.path_W.size(), 2u);
  EXPECT_EQ(plan.path_W.front(), start.p_W);
  EXPECT_EQ(plan.path_W.back(), plan.q_nbv.p_W);
  EXPECT_TRUE(planner.pathPlanner().isPathFree(map, plan.path_W));
  // Waypoints start at q_curr with its yaw and end at q_NBV with its yaw.
  ASSERT_GE(plan.waypoints.size(), 2u);
  EXPECT_EQ(plan.waypoints.front().p_W, start.p_W);
  EXPECT_NEAR(plan.waypoints.back().yaw_rad, plan.q_nbv.yaw_rad, 1e-12);
  EXPECT_TRUE(planner.hasPlan());
  EXPECT_EQ(planner.check(map, start, 1.0), ReplanReason::kNone);
  EXPECT_EQ(planner.check(map, start, config.theta_time_s + 0.1), ReplanReason::kPeriodic);
  EXPECT_EQ(planner.check(map, plan.q_nbv, 1.0), ReplanReason::kReached);
}

TEST_F(BlockFixture, ViewsDoNotDependOnTheThreadCount) {
  ExplorationPlanner::Config one = config, two = config;
  one.num_threads = 1;
  two.num_threads = 2;
  ExplorationPlanner a(one), b(two);
  const GlobalPlan pa = a.planGlobal(map, start, 0.0), pb = b.planGlobal(map, start, 0.0);
  ASSERT_EQ(pa.views.size(), pb.views.size());
  for (std::size_t i = 0; i < pa.views.size(); ++i) {
    ASSERT_EQ(pa.views[i].size(), pb.views[i].size());
    for (std::size_t k = 0; k < pa.views[i].size(); ++k)
      EXPECT_EQ(pa.views[i][k].q.p_W, pb.views[i][k].q.p_W);
  }
}

TEST_F(BlockFixture, AnIterationBudgetGivesTheSameTourOnAnyMachine) {
  // With gtsp_iterations the tour depends on the map and the seed only, not on how fast the
  // solver ran: a deadline of 10 s and one of 5 s (neither reached) give the same tour.
  // Every frontier counts, small clusters too: more clusters than the solver enumerates.
  ExplorationPlanner::Config all = config;
  all.min_cluster_voxels = 1;
  all.surface_distance_m = 0.0;
  ExplorationPlanner::Config slow = all, fast = all;
  slow.gtsp_iterations = fast.gtsp_iterations = 50;
  slow.gtsp_time_s = 10.0;
  fast.gtsp_time_s = 5.0;
  ExplorationPlanner a(slow), b(fast);
  const GlobalPlan pa = a.planGlobal(map, start, 0.0), pb = b.planGlobal(map, start, 0.0);
  ASSERT_EQ(pa.status, GlobalPlanStatus::kPlanned) << pa.message;
  ASSERT_EQ(pb.status, GlobalPlanStatus::kPlanned) << pb.message;
  ASSERT_GT(pa.clusters.size(), 7u) << "small enough to be solved exactly: no LNS to stop";
  EXPECT_EQ(pa.gtsp_iterations, 50);
  EXPECT_EQ(pb.gtsp_iterations, 50);
  ASSERT_EQ(pa.tour.size(), pb.tour.size());
  for (std::size_t k = 0; k < pa.tour.size(); ++k) EXPECT_EQ(pa.tour[k].p_W, pb.tour[k].p_W);
  EXPECT_EQ(pa.tour_time_s, pb.tour_time_s);
  ExplorationPlanner::Config bad = config;
  bad.gtsp_iterations = -1;
  std::string why;
  EXPECT_FALSE(bad.isValid(&why));
  EXPECT_NE(why.find("gtsp_iterations"), std::string::npos) << why;
}

TEST(PathPlanner, GoesAroundAWallAndNeverThroughUnknownSpace) {
  // A wall across x in [-3, 3] at y = 0, seen from both sides so that the space around its
  // ends is known free; a path from y = -3 to y = 3 must go around an end.
  BoxWorld world;
  world.boxes.emplace_back(Eigen::Vector3d(-30, -30, -1), Eigen::Vector3d(30, 30, 0));
  world.boxes.emplace_back(Eigen::Vector3d(-3, -0.2, 0), Eigen::Vector3d(3, 0.2, 6));
  volumetric::VolumetricMap map(test::blockMapConfig());
  const ViewCamera vc = test::smallViewCamera();
  for (const Eigen::Vector3d& p :
       {Eigen::Vector3d(0, -4, 2), Eigen::Vector3d(0, 4, 2), Eigen::Vector3d(-5, 0, 2),
        Eigen::Vector3d(5, 0, 2), Eigen::Vector3d(-5, -4, 2), Eigen::Vector3d(5, 4, 2)})
    test::lookAround(world, vc, p, &map, 12);
  PathPlanner::Config pc;
  pc.clearance.radius_m = 0.6;
  pc.clearance.min_altitude_m = 0.8;
  pc.planning_time_s = 0.5;
  PathPlanner planner(pc);
  std::vector<Eigen::Vector3d> path;
  std::string why;
  const Eigen::Vector3d a(0, -3, 2), b(0, 3, 2);
  ASSERT_TRUE(planner.plan(map, a, b, &path, &why)) << why;
  ASSERT_GE(path.size(), 3u);  // not the straight line through the wall
  for (std::size_t i = 1; i < path.size(); ++i) {
    const Eigen::Vector3d& p = path[i - 1];
    const Eigen::Vector3d& q = path[i];
    for (int k = 0; k <= 50; ++k) {
      const Eigen::Vector3d s = p + (q - p) * (k / 50.0);
      EXPECT_FALSE(world.inside(s, 0.55)) << s.transpose();
      if ((s - a).norm() > pc.start_relax_radius_m) {
        EXPECT_FALSE(map.isSphereInCollision(s, 0.55, /*unknown_is_occupied=*/true))
            << s.transpose();
      }
    }
  }
  // A goal inside unknown space (above the box top, never seen) is refused.
  EXPECT_FALSE(planner.plan(map, a, Eigen::Vector3d(0, 7.5, 5.8), &path, &why));
  // A goal in the wall is refused.
  EXPECT_FALSE(planner.plan(map, a, Eigen::Vector3d(0, 0, 2), &path, &why));
  EXPECT_NE(why.find("goal"), std::string::npos) << why;
}

TEST(PathPlanner, SidePassMovesAcrossTheViewOnAFreeSide) {
  // The wall across x in [-3, 3] at y = 0, and a post 1.2 m to the east of the view.
  BoxWorld world;
  world.boxes.emplace_back(Eigen::Vector3d(-30, -30, -1), Eigen::Vector3d(30, 30, 0));
  world.boxes.emplace_back(Eigen::Vector3d(-3, -0.2, 0), Eigen::Vector3d(3, 0.2, 6));
  world.boxes.emplace_back(Eigen::Vector3d(1.2, -3.4, 0), Eigen::Vector3d(1.6, -2.6, 6));
  volumetric::VolumetricMap map(test::blockMapConfig());
  const ViewCamera vc = test::smallViewCamera();
  for (const Eigen::Vector3d& p :
       {Eigen::Vector3d(0, -4, 2), Eigen::Vector3d(-3, -3, 2), Eigen::Vector3d(3, -4, 2)})
    test::lookAround(world, vc, p, &map, 12);
  PathPlanner::Config pc;
  pc.clearance.radius_m = 0.6;
  pc.clearance.min_altitude_m = 0.8;
  PathPlanner planner(pc);
  const ViewPose q{Eigen::Vector3d(0, -3, 2), M_PI / 2};  // facing the wall (+y)
  // Toward the west: the pass goes west (the body's left at this heading), keeping the yaw,
  // across the view (perpendicular to the optical axis).
  auto pass = planner.sidePass(map, q, 2.0, Eigen::Vector3d(-5, -3, 2));
  ASSERT_EQ(pass.size(), 2u);
  EXPECT_EQ(pass[0].p_W, q.p_W);
  EXPECT_NEAR((pass[1].p_W - Eigen::Vector3d(-2, -3, 2)).norm(), 0.0, 1e-9);
  EXPECT_EQ(pass[1].yaw_rad, q.yaw_rad);
  EXPECT_TRUE(planner.isPassFree(map, pass, q.p_W));
  // Toward the east the post blocks the pass: it goes west all the same.
  pass = planner.sidePass(map, q, 2.0, Eigen::Vector3d(5, -3, 2));
  ASSERT_EQ(pass.size(), 2u);
  EXPECT_LT(pass[1].p_W.x(), -1.9);
  // A second post to the west, mapped: both sides blocked, the view alone.
  world.boxes.emplace_back(Eigen::Vector3d(-1.6, -3.4, 0), Eigen::Vector3d(-1.2, -2.6, 6));
  test::lookAround(world, vc, Eigen::Vector3d(0, -4, 2), &map, 12);
  pass = planner.sidePass(map, q, 2.0, Eigen::Vector3d(5, -3, 2));
  ASSERT_EQ(pass.size(), 1u);
  EXPECT_EQ(pass[0].p_W, q.p_W);
  // No length, or a bad pose: the view alone.
  EXPECT_EQ(planner.sidePass(map, q, 0.0, q.p_W).size(), 1u);
  const ViewPose bad{Eigen::Vector3d(0, -3, 2), std::numeric_limits<double>::quiet_NaN()};
  EXPECT_EQ(planner.sidePass(map, bad, 2.0, q.p_W).size(), 1u);
}

TEST(PathPlanner, WaypointsTurnTheYawAsTheyFly) {
  PathPlanner planner(PathPlanner::Config{});
  const std::vector<Eigen::Vector3d> path{Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(4, 0, 1)};
  const auto w = planner.toWaypoints(path, 0.0, M_PI / 2);
  ASSERT_EQ(w.size(), 5u);  // every 1 m
  EXPECT_NEAR(w[2].yaw_rad, M_PI / 4, 1e-9);
  EXPECT_NEAR(w.back().yaw_rad, M_PI / 2, 1e-12);
  // The shorter way round: from 170 to -170 degrees turns by +20.
  const auto v = planner.toWaypoints(path, 170.0 * M_PI / 180, -170.0 * M_PI / 180);
  EXPECT_NEAR(v[2].yaw_rad, M_PI, 1e-9);
}

TEST(PathPlanner, FixatingWaypointsFaceTheTargetAsTheyFly) {
  PathPlanner planner(PathPlanner::Config{});
  // A leg along +x past a target 3 m to its north, ending at a view facing it.
  const std::vector<Eigen::Vector3d> path{Eigen::Vector3d(-4, 0, 1), Eigen::Vector3d(4, 0, 1)};
  const Eigen::Vector3d target(4, 3, 5);
  const double goal_yaw = M_PI / 2;
  const auto w = planner.toFixatingWaypoints(path, 0.0, goal_yaw, target, 2.0);
  ASSERT_EQ(w.size(), 9u);            // every 1 m
  EXPECT_EQ(w.front().yaw_rad, 0.0);  // where the vehicle is
  for (std::size_t i = 1; i + 1 < w.size(); ++i) {
    const Eigen::Vector2d to = (target - w[i].p_W).head<2>();
    EXPECT_NEAR(angleDifference(w[i].yaw_rad, std::atan2(to.y(), to.x())), 0.0, 1e-9) << i;
  }
  EXPECT_NEAR(w.back().yaw_rad, goal_yaw, 1e-12);
  // A leg that passes under the target keeps the interpolated yaw within min_range_m of it.
  const Eigen::Vector3d above(0, 0.5, 5);
  const auto u = planner.toFixatingWaypoints(path, 0.0, goal_yaw, above, 2.0);
  const auto plain = planner.toWaypoints(path, 0.0, goal_yaw);
  ASSERT_EQ(u.size(), plain.size());
  EXPECT_NEAR(u[4].yaw_rad, plain[4].yaw_rad, 1e-12);     // at (0, 0): 0.5 m from it
  EXPECT_NEAR(u[1].yaw_rad, std::atan2(0.5, 3.0), 1e-9);  // at (-3, 0): 3 m from it
  // A target that is not finite: the plain waypoints.
  const auto n = planner.toFixatingWaypoints(
      path, 0.0, goal_yaw, Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN()),
      2.0);
  EXPECT_NEAR(n[4].yaw_rad, plain[4].yaw_rad, 1e-12);
}

// The loop on the block world: fly every path (observing at each waypoint) until the planner
// says no frontier is left; it must end, with the box explored and the block's faces seen.
TEST_F(BlockFixture, LoopEndsWhenNoFrontierIsLeft) {
  ExplorationPlanner planner(config);
  ViewPose q = start;
  double t = 0.0;
  int steps = 0;
  GlobalPlanStatus last = GlobalPlanStatus::kInvalid;
  double flown = 0.0;
  for (; steps < 60; ++steps) {
    const GlobalPlan plan = planner.planGlobal(map, q, t);
    last = plan.status;
    if (plan.status != GlobalPlanStatus::kPlanned) break;
    for (const ViewPose& w : plan.waypoints) {
      flown += (w.p_W - q.p_W).norm();
      q = w;
      test::observe(world, config.sampling.camera, q, &map);
      EXPECT_FALSE(world.inside(q.p_W, 0.5)) << q.p_W.transpose();
    }
    t += travelTime(plan.waypoints, config.motion);
    planner.noteReached();
  }
  EXPECT_TRUE(last == GlobalPlanStatus::kNoFrontier || last == GlobalPlanStatus::kNoView)
      << toString(last) << " after " << steps << " steps";
  EXPECT_LT(steps, 60);
  EXPECT_GT(map.exploredFraction(), 0.6);
  // All four sides of the block were seen: occupied voxels on each face.
  const auto occupied = map.occupiedVoxels(true);
  int faces[4] = {0, 0, 0, 0};
  for (const auto& p : occupied) {
    if (p.z() < 0.5) continue;
    if (std::abs(p.x() + 2.1) < 0.25) ++faces[0];
    if (std::abs(p.x() - 2.1) < 0.25) ++faces[1];
    if (std::abs(p.y() + 1.6) < 0.25) ++faces[2];
    if (std::abs(p.y() - 1.6) < 0.25) ++faces[3];
  }
  for (int f = 0; f < 4; ++f) EXPECT_GT(faces[f], 20) << "face " << f;
  RecordProperty("steps", steps);
  RecordProperty("flown_m", static_cast<int>(flown));
}

TEST_F(BlockFixture, SharedViewsJoinTheSetsOfTheClustersTheySee) {
  ExplorationPlanner planner(config);
  const GlobalPlan plan = planner.planGlobal(map, start, 0.0);
  ASSERT_EQ(plan.status, GlobalPlanStatus::kPlanned) << plan.message;
  EXPECT_GT(plan.views_shared, 0u);
  // Every view in a cluster's set, its own or shared, sees more than the minimum share of
  // the voxels it was checked on (own: the sampler's max_checked_voxels; shared:
  // shared_checked_voxels), and the shared ones come after the own ones.
  for (std::size_t j = 0; j < plan.clusters.size(); ++j) {
    EXPECT_LE(plan.views[j].size(), static_cast<std::size_t>(config.sampling.max_views_per_cluster +
                                                             config.max_shared_views));
    bool shared_seen = false;
    for (const ClusterView& v : plan.views[j]) {
      EXPECT_TRUE(v.shared || !shared_seen) << "an own view after a shared one, cluster " << j;
      shared_seen = shared_seen || v.shared;
      const auto checked =
          subsample(plan.clusters[j].voxels_W,
                    static_cast<std::size_t>(v.shared ? config.shared_checked_voxels
                                                      : config.sampling.max_checked_voxels));
      const double seen = static_cast<double>(countSeen(map, config.sampling.camera, v.q, checked)) /
                          static_cast<double>(checked.size());
      EXPECT_GT(seen, config.sampling.min_seen_fraction) << "cluster " << j;
      EXPECT_NEAR(seen, v.seen_fraction, 1e-12) << "cluster " << j;
    }
  }
  // Off: only own views. The sets with shared views are supersets, so the tour is no longer
  // (the instance is small enough for the solver's optimum).
  ExplorationPlanner::Config off = config;
  off.max_shared_views = 0;
  ExplorationPlanner alone(off);
  const GlobalPlan own = alone.planGlobal(map, start, 0.0);
  EXPECT_EQ(own.views_shared, 0u);
  EXPECT_GE(own.tour_time_s, plan.tour_time_s - 1e-9);
}

TEST(ExplorationPlanner, FrontierFarFromEverySurfaceIsIgnored) {
  // Only empty air in view: a camera high in the box looking up at nothing frees a cone,
  // whose end is frontier with no surface near it.
  volumetric::VolumetricMap map(test::blockMapConfig());
  const BoxWorld air;  // no boxes at all
  ExplorationPlanner::Config config = smallConfig();
  const ViewPose q{Eigen::Vector3d(0, 0, 3), 0.0};
  test::lookAround(air, config.sampling.camera, q.p_W, &map);
  ASSERT_GT(map.numFrontiers(), 0u);
  ASSERT_EQ(map.occupiedVoxels(true).size(), 0u);
  ExplorationPlanner surface(config);
  GlobalPlan plan = surface.planGlobal(map, q, 0.0);
  EXPECT_EQ(plan.status, GlobalPlanStatus::kNoFrontier) << plan.message;
  EXPECT_GT(plan.clusters_off_surface, 0u);
  EXPECT_NE(plan.message.find("far from every surface"), std::string::npos) << plan.message;
  // surface_distance_m = 0: plain frontier exploration, the air counts.
  config.surface_distance_m = 0.0;
  ExplorationPlanner all(config);
  plan = all.planGlobal(map, q, 0.0);
  EXPECT_FALSE(plan.clusters.empty());
  EXPECT_EQ(plan.clusters_off_surface, 0u);
  // With the block and the ground in view, what is kept lies along their surfaces.
  const BoxWorld world = test::blockWorld();
  volumetric::VolumetricMap seen(test::blockMapConfig());
  test::lookAround(world, config.sampling.camera, Eigen::Vector3d(0, -6, 1.5), &seen);
  ExplorationPlanner kept(smallConfig());
  plan = kept.planGlobal(seen, {Eigen::Vector3d(0, -6, 1.5), M_PI / 2}, 0.0);
  ASSERT_FALSE(plan.clusters.empty()) << plan.message;
  for (const auto& c : plan.clusters) {
    std::size_t near = 0;
    for (const auto& v : c.voxels_W) near += seen.isSphereInCollision(v, 0.6, false);
    EXPECT_GE(near, 3u);
  }
}

// The ground is not the structure: once something above the ground band is in the map, a
// frontier beside nothing but the ground (the edge of the ground seen so far) is ignored.
TEST(ExplorationPlanner, GroundOnlyFrontierCountsUntilTheStructureIsSeen) {
  ExplorationPlanner::Config config = smallConfig();
  ASSERT_GT(config.ground_band_m, 0.0);
  const Eigen::Vector3d p(0, -6, 1.5);
  const ViewPose q{p, M_PI / 2};
  BoxWorld ground;
  ground.boxes.emplace_back(Eigen::Vector3d(-30, -30, -1), Eigen::Vector3d(30, 30, 0));
  volumetric::VolumetricMap flat(test::blockMapConfig());
  test::lookAround(ground, config.sampling.camera, p, &flat);
  ExplorationPlanner first(config);
  GlobalPlan plan = first.planGlobal(flat, q, 0.0);
  // Nothing but the ground in view: its frontier leads on.
  EXPECT_FALSE(plan.clusters.empty()) << plan.message;

  volumetric::VolumetricMap seen(test::blockMapConfig());
  test::lookAround(test::blockWorld(), config.sampling.camera, p, &seen);
  ExplorationPlanner banded(config);
  const GlobalPlan with_band = banded.planGlobal(seen, q, 0.0);
  ASSERT_FALSE(with_band.clusters.empty()) << with_band.message;
  for (const auto& c : with_band.clusters) {
    std::size_t near = 0;
    for (const auto& v : c.voxels_W) near += seen.isOccupiedNear(v, 0.6, config.ground_band_m);
    EXPECT_GE(near, 3u) << "cluster at " << c.centroid_W.transpose();
  }
  config.ground_band_m = 0.0;
  ExplorationPlanner plain(config);
  const GlobalPlan without = plain.planGlobal(seen, q, 0.0);
  EXPECT_GT(with_band.clusters_off_surface, without.clusters_off_surface);
}

// As with MVS depth maps: no depth on the sky, and no free ray for it, so the frontier toward
// the sky can never be cleared. Observing it from distinct configurations exhausts it.
TEST(ExplorationPlanner, FrontiersThatStayInViewAreExhausted) {
  const BoxWorld world = test::blockWorld();
  volumetric::VolumetricMap::Config mc = test::blockMapConfig();
  mc.free_no_depth_range_m = 0.0;
  volumetric::VolumetricMap map(mc);
  ExplorationPlanner::Config config = smallConfig();
  config.max_observations = 3;
  ExplorationPlanner planner(config);
  const Eigen::Vector3d p(0, -6, 1.5);
  test::lookAround(world, config.sampling.camera, p, &map);
  const std::size_t frontiers = map.numFrontiers();
  ASSERT_GT(frontiers, 0u);
  // Hovering in place counts once.
  EXPECT_GT(planner.observe(map, {p, M_PI / 2}), 0u);
  EXPECT_EQ(planner.observe(map, {p, M_PI / 2}), 0u);
  EXPECT_EQ(planner.observe(map, {p + Eigen::Vector3d(0.3, 0, 0), M_PI / 2 + 0.1}), 0u);
  EXPECT_EQ(planner.exhaustedVoxels(), 0u);
  // Two more distinct looks (turned by 40 degrees each; nothing new is integrated, as when
  // MVS gives no depth there): what stayed in view all three times is exhausted.
  EXPECT_GT(planner.observe(map, {p, M_PI / 2 + 0.7}), 0u);
  EXPECT_GT(planner.observe(map, {p, M_PI / 2 + 1.4}), 0u);
  const std::size_t exhausted = planner.exhaustedVoxels();
  EXPECT_GT(exhausted, 0u);
  EXPECT_LT(exhausted, frontiers);
  const GlobalPlan plan = planner.planGlobal(map, {p, M_PI / 2}, 0.0);
  EXPECT_GT(plan.voxels_exhausted, 0u);
  for (const auto& c : plan.clusters)
    for (const auto& v : c.voxels_W) {
      // No exhausted voxel is left in a cluster: the planner never aims at them again.
      EXPECT_FALSE(config.sampling.camera.inFrustum({p, M_PI / 2}, v) &&
                   config.sampling.camera.inFrustum({p, M_PI / 2 + 0.7}, v) &&
                   config.sampling.camera.inFrustum({p, M_PI / 2 + 1.4}, v) &&
                   map.isSegmentFree(p, v, true));
    }
  // Off: nothing is ever exhausted.
  config.max_observations = 0;
  ExplorationPlanner off(config);
  EXPECT_EQ(off.observe(map, {p, 0.0}), 0u);
  EXPECT_EQ(off.exhaustedVoxels(), 0u);
}

TEST(ExplorationPlanner, EmptyAndInvalidInputsEndCleanly) {
  ExplorationPlanner planner(smallConfig());
  volumetric::VolumetricMap empty(test::blockMapConfig());
  // All unknown: no frontier.
  GlobalPlan plan = planner.planGlobal(empty, {Eigen::Vector3d(0, 0, 2), 0.0}, 0.0);
  EXPECT_EQ(plan.status, GlobalPlanStatus::kNoFrontier) << plan.message;
  EXPECT_FALSE(planner.hasPlan());
  EXPECT_EQ(planner.check(empty, {Eigen::Vector3d(0, 0, 2), 0.0}, 0.0), ReplanReason::kNoPlan);
  plan = planner.planGlobal(empty, {Eigen::Vector3d(NAN, 0, 2), 0.0}, 0.0);
  EXPECT_EQ(plan.status, GlobalPlanStatus::kInvalid);
  ExplorationPlanner::Config bad = smallConfig();
  bad.gtsp_time_s = 0.0;
  std::string why;
  EXPECT_FALSE(bad.isValid(&why));
  EXPECT_NE(why.find("gtsp_time_s"), std::string::npos);
  EXPECT_THROW(ExplorationPlanner{bad}, std::invalid_argument);
}

}  // namespace
}  // namespace planning
}  // namespace active_mvs
