// Unit tests of the local half of the paper's planner (PAPER.md V.B-V.D): the inspection path
// through reference views refined by CMA-ES, the memory of inspected targets, the slot in the
// exploration loop (ExplorationPlanner::setLocalPath).
#include <cmath>
#include <limits>
#include <stdexcept>

#include <gtest/gtest.h>

#include "active_mvs/planning/exploration_planner.h"
#include "active_mvs/planning/local_planner.h"
#include "box_world.h"

namespace active_mvs {
namespace planning {
namespace {

LocalPlanner::Config smallConfig() {
  LocalPlanner::Config c;
  c.inspection.camera = c.optimizer.camera = test::smallViewCamera();
  c.inspection.paths.clearance.radius_m = 0.5;
  c.inspection.paths.clearance.min_altitude_m = 0.8;
  c.inspection.paths.planning_time_s = 0.2;
  c.optimizer.paths = c.inspection.paths;
  c.inspection.min_distance_m = 2.0;
  c.inspection.max_distance_m = 4.5;
  c.inspection.candidates_per_target = 48;
  c.optimizer.search_radius_m = 1.0;
  c.optimizer.max_evaluations = 120;
  c.optimizer.time_budget_s = 5.0;  // the evaluation limit stops it (reproducible)
  return c;
}

struct LocalFixture : ::testing::Test {
  LocalFixture() : world(test::blockWorld()), map(test::blockRingMap()) {}
  test::BoxWorld world;
  const volumetric::VolumetricMap& map;
  InspectionTarget south{Eigen::Vector3d(0, -1.5, 1.5), -Eigen::Vector3d::UnitY(), 0.5};
  ViewPose q_curr{Eigen::Vector3d(-5, -5.5, 1.5), 0.0};
  ViewPose q_nbv{Eigen::Vector3d(5, -5.5, 1.5), 0.0};
};

void expectFree(const volumetric::VolumetricMap& map, const PathPlanner::Config& paths,
                const std::vector<ViewPose>& waypoints) {
  std::vector<Eigen::Vector3d> p;
  for (const ViewPose& w : waypoints) p.push_back(w.p_W);
  EXPECT_TRUE(PathPlanner(paths).isPathFree(map, p));
}

TEST_F(LocalFixture, InspectionPathRunsFromQcurrThroughTheRefsToQnbv) {
  for (const bool optimize : {false, true}) {
    LocalPlanner::Config config = smallConfig();
    config.optimize = optimize;
    LocalPlanner planner(config);
    const LocalPlan plan = planner.plan(map, {south}, q_curr, q_nbv);
    ASSERT_TRUE(plan.ok) << plan.message;
    ASSERT_EQ(plan.refs.size(), 1u);
    EXPECT_EQ(plan.refs[0].target_W, south.p_W);
    ASSERT_EQ(plan.segments.size(), 2u);  // q_curr -> ref, ref -> q_NBV
    EXPECT_LT((plan.waypoints.front().p_W - q_curr.p_W).norm(), 1e-9);
    EXPECT_LT((plan.waypoints.back().p_W - q_nbv.p_W).norm(), 1e-9);
    ASSERT_EQ(plan.path_W.size(), plan.waypoints.size());
    expectFree(map, config.inspection.paths, plan.waypoints);
    for (const auto& seg : plan.segments) {
      // Never worse than the joined path, and within the budget when optimised.
      EXPECT_GE(seg.ig / seg.time_s, seg.ig_initial / seg.time_initial_s - 1e-9) << seg.message;
      if (optimize) {
        EXPECT_LE(seg.time_s, seg.budget_s + 1e-9) << seg.message;
      }
    }
    if (!optimize) {
      EXPECT_EQ(plan.segments_improved, 0);
    }
    EXPECT_EQ(planner.currentRefs().size(), 1u);
  }
}

TEST_F(LocalFixture, AnInspectedTargetIsGivenUpOn) {
  LocalPlanner planner(smallConfig());
  const LocalPlan first = planner.plan(map, {south}, q_curr, q_nbv);
  ASSERT_TRUE(first.ok) << first.message;
  // Far from the ref: nothing passed.
  EXPECT_EQ(planner.notePose(q_curr), 0);
  EXPECT_FALSE(planner.givenUp(south.p_W));
  // Through it: one visit of its target, which is then given up on (max_visits 1).
  EXPECT_EQ(planner.notePose(first.refs[0].q), 1);
  EXPECT_EQ(planner.visits(), 1u);
  EXPECT_TRUE(planner.currentRefs().empty());
  EXPECT_TRUE(planner.givenUp(south.p_W));
  const LocalPlan second = planner.plan(map, {south}, q_curr, q_nbv);
  EXPECT_FALSE(second.ok);
  EXPECT_EQ(second.targets_given_up, 1u);
  EXPECT_NE(second.message.find("given up"), std::string::npos) << second.message;
}

TEST_F(LocalFixture, TheLoopFliesTheLocalPathInItsSlot) {
  ExplorationPlanner::Config config;
  config.sampling.camera = test::smallViewCamera();
  config.sampling.clearance = smallConfig().inspection.paths.clearance;
  config.paths = smallConfig().inspection.paths;
  ExplorationPlanner explorer(config);
  // No plan: nothing to put a local path into.
  EXPECT_FALSE(explorer.setLocalPath({q_nbv.p_W}, {q_nbv}, 0.0));
  const GlobalPlan global = explorer.planGlobal(map, q_curr, 0.0);
  ASSERT_EQ(global.status, GlobalPlanStatus::kPlanned) << global.message;
  LocalPlanner planner(smallConfig());
  const ViewPose nbv = explorer.currentPlan().q_nbv;
  const LocalPlan local = planner.plan(map, {south}, q_curr, nbv);
  if (!local.ok) GTEST_SKIP() << "no inspection path to this q_NBV: " << local.message;
  // A path that does not end at q_NBV is refused; the local one is taken and checked.
  EXPECT_FALSE(explorer.setLocalPath({q_curr.p_W}, {q_curr}, 1.0));
  ASSERT_TRUE(explorer.setLocalPath(local.path_W, local.waypoints, 1.0));
  EXPECT_EQ(explorer.currentPlan().path_W.size(), local.path_W.size());
  EXPECT_EQ(explorer.check(map, q_curr, 2.0), ReplanReason::kNone);
  EXPECT_EQ(explorer.check(map, q_curr, 1.0 + config.theta_time_s), ReplanReason::kPeriodic);
}

TEST(LocalPlannerTargets, FromTheExtractionsTargetsOnly) {
  TargetSurfaceExtractor::Result r;
  r.ok = true;
  r.clusters.resize(3);
  r.clusters[1].mean_W = Eigen::Vector3d(1, 2, 3);
  r.clusters[1].normal_W = Eigen::Vector3d::UnitX();
  r.clusters[1].confidence = 0.7;
  r.targets = {1, 7, -1};  // out of range ids are skipped
  const auto targets = inspectionTargets(r);
  ASSERT_EQ(targets.size(), 1u);
  EXPECT_EQ(targets[0].p_W, Eigen::Vector3d(1, 2, 3));
  EXPECT_EQ(targets[0].n_W, Eigen::Vector3d::UnitX());
  EXPECT_DOUBLE_EQ(targets[0].confidence, 0.7);
  r.ok = false;
  EXPECT_TRUE(inspectionTargets(r).empty());
}

TEST_F(LocalFixture, BadInputGivesAMessageNotACrash) {
  LocalPlanner planner(smallConfig());
  EXPECT_FALSE(planner.plan(map, {}, q_curr, q_nbv).ok);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const LocalPlan bad = planner.plan(map, {south}, {Eigen::Vector3d(nan, 0, 1), 0.0}, q_nbv);
  EXPECT_FALSE(bad.ok);
  EXPECT_FALSE(bad.message.empty());
  LocalPlanner::Config c = smallConfig();
  c.max_visits = 0;
  std::string why;
  EXPECT_FALSE(c.isValid(&why));
  EXPECT_NE(why.find("max_visits"), std::string::npos);
  EXPECT_THROW(LocalPlanner{c}, std::invalid_argument);
  c = smallConfig();
  c.inspection.gamma = 0.5;
  EXPECT_FALSE(c.isValid(&why));
  EXPECT_NE(why.find("inspection/gamma"), std::string::npos);
}

}  // namespace
}  // namespace planning
}  // namespace active_mvs
