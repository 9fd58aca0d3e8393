// Unit tests of the local inspection path planning (PAPER.md V.C) on a synthetic block world:
// views from the inverted frustum see their target, the gamma detour bound, the GTSP tour
// from q_curr through one view per target to q_NBV, collision-free legs, bad input.
#include <cmath>
#include <limits>
#include <stdexcept>

#include <gtest/gtest.h>

#include "active_mvs/planning/inspection_planner.h"
#include "box_world.h"

namespace active_mvs {
namespace planning {
namespace {

InspectionPlanner::Config smallConfig() {
  InspectionPlanner::Config c;
  c.camera = test::smallViewCamera();
  c.paths.clearance.radius_m = 0.5;
  c.paths.clearance.min_altitude_m = 0.8;
  c.paths.planning_time_s = 0.2;
  c.min_distance_m = 2.0;
  c.max_distance_m = 4.5;
  c.candidates_per_target = 48;
  return c;
}

struct InspectionFixture : ::testing::Test {
  InspectionFixture() : world(test::blockWorld()), map(test::blockRingMap()) {}
  test::BoxWorld world;
  const volumetric::VolumetricMap& map;
  // The middle of the block's south face (y = -1.5) and of its east face (x = 2).
  InspectionTarget south{Eigen::Vector3d(0, -1.5, 1.5), -Eigen::Vector3d::UnitY(), 0.5};
  InspectionTarget east{Eigen::Vector3d(2, 0, 1.5), Eigen::Vector3d::UnitX(), 1.0};
};

TEST_F(InspectionFixture, ViewsSeeTheirTargetFromFreeSpaceWithinTheFrustumCone) {
  const InspectionPlanner::Config config = smallConfig();
  const InspectionPlanner planner(config);
  InspectionPlan stats;
  const auto views = planner.sampleViews(map, south, 3, 11, &stats);
  ASSERT_FALSE(views.empty());
  EXPECT_LE(views.size(), static_cast<std::size_t>(config.max_views_per_target));
  EXPECT_EQ(stats.candidates, static_cast<std::size_t>(config.candidates_per_target));
  for (std::size_t k = 0; k < views.size(); ++k) {
    const InspectionView& v = views[k];
    EXPECT_EQ(v.target, 3);
    EXPECT_TRUE(config.paths.clearance.isFree(map, v.q.p_W));
    EXPECT_FALSE(world.inside(v.q.p_W, 0.4));
    EXPECT_TRUE(config.camera.inFrustum(v.q, south.p_W));
    const Eigen::Vector3d to_view = v.q.p_W - south.p_W;
    EXPECT_GE(to_view.norm(), config.min_distance_m - 1e-9);
    EXPECT_LE(to_view.norm(), config.max_distance_m + 1e-9);
    EXPECT_GE(to_view.normalized().dot(south.n_W), std::cos(config.max_incidence_rad) - 1e-9);
    EXPECT_GT(v.score, 0.0);
    if (k > 0) {
      EXPECT_LE(v.score, views[k - 1].score);  // best first
    }
  }
  // Deterministic for a seed.
  const auto again = planner.sampleViews(map, south, 3, 11, nullptr);
  ASSERT_EQ(again.size(), views.size());
  for (std::size_t k = 0; k < views.size(); ++k) EXPECT_EQ(again[k].q.p_W, views[k].q.p_W);
}

TEST_F(InspectionFixture, TargetFacingIntoTheBlockHasNoView) {
  // The normal points into the block: every view is inside it, or behind the face.
  InspectionTarget inward = south;
  inward.n_W = Eigen::Vector3d::UnitY();
  InspectionPlan stats;
  EXPECT_TRUE(InspectionPlanner(smallConfig()).sampleViews(map, inward, 0, 1, &stats).empty());
  EXPECT_GT(stats.not_free + stats.occluded + stats.not_in_view, 0u);
}

TEST_F(InspectionFixture, TourRunsFromQcurrThroughOneViewPerTargetToQnbv) {
  const InspectionPlanner planner(smallConfig());
  const ViewPose q_curr{Eigen::Vector3d(-5, -5, 1.5), 0.0};
  const ViewPose q_nbv{Eigen::Vector3d(5, 4, 1.5), M_PI / 2};
  const InspectionPlan plan = planner.plan(map, {south, east}, q_curr, q_nbv);
  ASSERT_EQ(plan.status, InspectionStatus::kPlanned) << plan.message;
  ASSERT_EQ(plan.refs.size(), 2u) << plan.message;
  ASSERT_EQ(plan.tour.size(), 4u);
  EXPECT_EQ(plan.tour.front().p_W, q_curr.p_W);
  EXPECT_EQ(plan.tour.back().p_W, q_nbv.p_W);
  // South is on the way first, then east; each ref is a view of its own target.
  EXPECT_EQ(plan.refs[0].target, 0);
  EXPECT_EQ(plan.refs[1].target, 1);
  for (const InspectionView& r : plan.refs) {
    const InspectionTarget& t = r.target == 0 ? south : east;
    EXPECT_TRUE(smallConfig().camera.inFrustum(r.q, t.p_W));
    EXPECT_TRUE(planner.withinDetour(q_curr.p_W, r.q.p_W, q_nbv.p_W));
  }
  // Legs join consecutive tour configurations and are collision-free.
  const PathPlanner paths(smallConfig().paths);
  ASSERT_EQ(plan.legs_W.size(), 3u);
  for (std::size_t k = 0; k < plan.legs_W.size(); ++k) {
    EXPECT_TRUE((plan.legs_W[k].front() - plan.tour[k].p_W).norm() < 1e-9);
    EXPECT_TRUE((plan.legs_W[k].back() - plan.tour[k + 1].p_W).norm() < 1e-9);
    EXPECT_TRUE(paths.isPathFree(map, plan.legs_W[k]));
  }
  ASSERT_FALSE(plan.waypoints.empty());
  EXPECT_TRUE((plan.waypoints.front().p_W - q_curr.p_W).norm() < 1e-9);
  EXPECT_TRUE((plan.waypoints.back().p_W - q_nbv.p_W).norm() < 1e-9);
  for (const ViewPose& w : plan.waypoints) EXPECT_FALSE(world.inside(w.p_W, 0.4));
}

TEST_F(InspectionFixture, GammaRejectsViewsOffTheDirectPath) {
  const ViewPose q_curr{Eigen::Vector3d(-5, -5.5, 1.5), 0.0};
  const ViewPose q_nbv{Eigen::Vector3d(5, -5.5, 1.5), 0.0};
  InspectionPlanner::Config config = smallConfig();
  const InspectionPlan ok = InspectionPlanner(config).plan(map, {south}, q_curr, q_nbv);
  ASSERT_EQ(ok.status, InspectionStatus::kPlanned) << ok.message;
  EXPECT_LE(pathLength(std::vector<Eigen::Vector3d>{q_curr.p_W, ok.refs[0].q.p_W, q_nbv.p_W}),
            config.gamma * 10.0 + 1e-9);
  // gamma = 1: only a view exactly on the line would pass.
  config.gamma = 1.0;
  const InspectionPlan tight = InspectionPlanner(config).plan(map, {south}, q_curr, q_nbv);
  EXPECT_EQ(tight.status, InspectionStatus::kNoView) << tight.message;
  EXPECT_GT(tight.detour, 0u);
  EXPECT_NE(tight.message.find("gamma"), std::string::npos) << tight.message;
  // A target far off the path is not even sampled.
  const InspectionPlan far =
      InspectionPlanner(smallConfig())
          .plan(map, {east}, {Eigen::Vector3d(-6, -6, 1.5), 0.0}, {Eigen::Vector3d(-5, -6, 1.5), 0.0});
  EXPECT_EQ(far.status, InspectionStatus::kNoTarget) << far.message;
  EXPECT_EQ(far.candidates, 0u);
}

TEST_F(InspectionFixture, AtMostMaxTargetsLeastConfidentFirst) {
  InspectionPlanner::Config config = smallConfig();
  config.max_targets = 1;
  const ViewPose q_curr{Eigen::Vector3d(-5, -5, 1.5), 0.0};
  const ViewPose q_nbv{Eigen::Vector3d(5, 4, 1.5), M_PI / 2};
  const InspectionPlan plan = InspectionPlanner(config).plan(map, {east, south}, q_curr, q_nbv);
  ASSERT_EQ(plan.status, InspectionStatus::kPlanned) << plan.message;
  ASSERT_EQ(plan.refs.size(), 1u);
  EXPECT_EQ(plan.refs[0].target, 1);  // south: confidence 0.5 < 1.0
}

TEST_F(InspectionFixture, BadInputGivesAStatusNotACrash) {
  const InspectionPlanner planner(smallConfig());
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const ViewPose q{Eigen::Vector3d(-5, -5, 1.5), 0.0};
  EXPECT_EQ(planner.plan(map, {south}, {Eigen::Vector3d(nan, 0, 1), 0.0}, q).status,
            InspectionStatus::kInvalid);
  EXPECT_EQ(planner.plan(map, {south}, q, {q.p_W, nan}).status, InspectionStatus::kInvalid);
  EXPECT_EQ(planner.plan(map, {}, q, q).status, InspectionStatus::kNoTarget);
  InspectionTarget broken = south;
  broken.p_W.x() = nan;
  EXPECT_EQ(planner.plan(map, {broken}, q, {Eigen::Vector3d(5, -5, 1.5), 0.0}).status,
            InspectionStatus::kNoTarget);
  broken = south;
  broken.n_W.setZero();
  EXPECT_TRUE(planner.sampleViews(map, broken, 0, 1, nullptr).empty());
  // An empty map: nothing is known free, so no view.
  const volumetric::VolumetricMap empty(test::blockMapConfig());
  EXPECT_EQ(planner.plan(empty, {south}, q, {Eigen::Vector3d(5, -5, 1.5), 0.0}).status,
            InspectionStatus::kNoView);
}

TEST(InspectionPlannerConfig, RejectsBadFieldsByName) {
  InspectionPlanner::Config c = smallConfig();
  EXPECT_TRUE(c.isValid(nullptr));
  std::string why;
  c.gamma = 0.9;
  EXPECT_FALSE(c.isValid(&why));
  EXPECT_NE(why.find("gamma"), std::string::npos);
  EXPECT_THROW(InspectionPlanner{c}, std::invalid_argument);
  c = smallConfig();
  c.max_distance_m = 1.0;  // below min_distance_m
  EXPECT_FALSE(c.isValid(&why));
  EXPECT_NE(why.find("max_distance_m"), std::string::npos);
  c = smallConfig();
  c.max_incidence_rad = M_PI / 2;
  EXPECT_FALSE(c.isValid(&why));
  EXPECT_NE(why.find("max_incidence"), std::string::npos);
}

}  // namespace
}  // namespace planning
}  // namespace active_mvs
