// Unit tests of the trajectory optimisation (PAPER.md V.D.2, Eqs. 6-7) on the block world of
// box_world.h: the information gain of Eq. 7 and the CMA-ES segment optimiser.
#include <cmath>
#include <limits>
#include <memory>
#include <stdexcept>

#include <gtest/gtest.h>

#include "active_mvs/planning/trajectory_optimizer.h"
#include "box_world.h"

namespace active_mvs {
namespace planning {
namespace {

using test::BoxWorld;

TrajectoryOptimizer::Config smallConfig() {
  TrajectoryOptimizer::Config c;
  c.camera = test::smallViewCamera();
  c.heuristics.border_px = 1.0;
  c.paths.clearance.radius_m = 0.6;
  c.paths.clearance.min_altitude_m = 0.8;
  c.paths.vehicle_radius_m = 0.4;
  return c;
}

// A target on the block's south face (y = -1.5) and its reference view 4.5 m in front of it.
ReferenceView southFaceRef() {
  ReferenceView r;
  r.q = {Eigen::Vector3d(0, -6, 1.5), M_PI / 2};
  r.target_W = Eigen::Vector3d(0, -1.5, 1.5);
  r.target_normal_W = -Eigen::Vector3d::UnitY();
  return r;
}

// The block world mapped by turns on the spot at three places along y = -6 (each one's blind
// spot above and below is seen from the others); built once per world, shared read-only.
std::unique_ptr<volumetric::VolumetricMap> mapOf(const BoxWorld& world) {
  auto map = std::make_unique<volumetric::VolumetricMap>(test::blockMapConfig());
  for (double x : {-3.0, 0.0, 3.0})
    test::lookAround(world, smallConfig().camera, Eigen::Vector3d(x, -6, 1.5), map.get());
  return map;
}

BoxWorld walledWorld() {
  BoxWorld w = test::blockWorld();
  // A wall between y = -6 and the block's south face.
  w.boxes.emplace_back(Eigen::Vector3d(-3, -4.0, 0), Eigen::Vector3d(3, -3.8, 4));
  return w;
}

struct TrajectoryOptimizerTest : ::testing::Test {
  static void SetUpTestSuite() { block_map = mapOf(test::blockWorld()); }
  static void TearDownTestSuite() { block_map.reset(); }
  static std::unique_ptr<volumetric::VolumetricMap> block_map;
  const volumetric::VolumetricMap& map = *block_map;
  TrajectoryOptimizer::Config config = smallConfig();
};
std::unique_ptr<volumetric::VolumetricMap> TrajectoryOptimizerTest::block_map;

// Every edge of the path is free by the planner's own test (relaxed around its start).
bool pathFree(const TrajectoryOptimizer::Config& config, const volumetric::VolumetricMap& map,
              const std::vector<ViewPose>& path) {
  PathPlanner planner(config.paths);
  for (std::size_t i = 1; i < path.size(); ++i)
    if (!planner.isSegmentFree(map, path[i - 1].p_W, path[i].p_W, path.front().p_W)) return false;
  return true;
}

TEST(TrajectoryOptimizerConfig, InvalidFieldsAreNamed) {
  TrajectoryOptimizer::Config c = smallConfig();
  std::string why;
  EXPECT_TRUE(c.isValid(&why)) << why;
  c.budget_factor = 0.9;
  EXPECT_FALSE(c.isValid(&why));
  EXPECT_NE(why.find("budget_factor"), std::string::npos);
  EXPECT_THROW(TrajectoryOptimizer{c}, std::invalid_argument);
  c = smallConfig();
  c.sample_interval_s = 0.0;
  EXPECT_FALSE(c.isValid(&why));
  EXPECT_NE(why.find("sample_interval_s"), std::string::npos);
  c = smallConfig();
  c.paths.check_step_m = -1.0;
  EXPECT_FALSE(c.isValid(&why));
  EXPECT_NE(why.find("paths/check_step_m"), std::string::npos);
  c = smallConfig();
  c.control_points = 0;
  EXPECT_FALSE(c.isValid(nullptr));
}

TEST_F(TrajectoryOptimizerTest, GainIsHigherLookingAtTheTargetWithParallaxThanLookingAway) {
  TrajectoryOptimizer opt(config);
  const ReferenceView ref = southFaceRef();
  // 1.2 m beside the reference, 4.5 m from the target: atan(1.2 / 4.5) = 15 degrees of
  // parallax. The path runs 1.5 m (3 s: samples at 1 s and 2 s) around that place.
  const double look = yawToward(Eigen::Vector3d(-1.2, -6, 1.5), ref.target_W, 0.0);
  const std::vector<ViewPose> looking{{Eigen::Vector3d(-1.95, -6, 1.5), look},
                                      {Eigen::Vector3d(-0.45, -6, 1.5), look}};
  const std::vector<ViewPose> away{{Eigen::Vector3d(-1.95, -6, 1.5), -M_PI / 2},
                                   {Eigen::Vector3d(-0.45, -6, 1.5), -M_PI / 2}};
  const double ig_look = opt.informationGain(map, looking, {ref});
  EXPECT_GT(ig_look, 1.0);  // two samples near the best parallax score about 0.8 each
  EXPECT_LE(ig_look, 2.0);
  EXPECT_EQ(opt.informationGain(map, away, {ref}), 0.0);
  // The same place looked from at no parallax (on the reference itself) scores less.
  const std::vector<ViewPose> on_ref{{Eigen::Vector3d(-0.75, -6, 1.5), M_PI / 2},
                                     {Eigen::Vector3d(0.75, -6, 1.5), M_PI / 2}};
  EXPECT_LT(opt.informationGain(map, on_ref, {ref}), ig_look);
  // No refs, or fewer than two poses: nothing.
  EXPECT_EQ(opt.informationGain(map, looking, {}), 0.0);
  EXPECT_EQ(opt.informationGain(map, {looking.front()}, {ref}), 0.0);
}

TEST_F(TrajectoryOptimizerTest, AWallBetweenGivesNoGainWithOcclusion) {
  const ReferenceView ref = southFaceRef();
  const double look = yawToward(Eigen::Vector3d(-1.2, -6, 1.5), ref.target_W, 0.0);
  const std::vector<ViewPose> looking{{Eigen::Vector3d(-1.95, -6, 1.5), look},
                                      {Eigen::Vector3d(-0.45, -6, 1.5), look}};
  const auto walled = mapOf(walledWorld());
  EXPECT_EQ(TrajectoryOptimizer(config).informationGain(*walled, looking, {ref}), 0.0);
  // The same path in the block world without the wall sees it.
  EXPECT_GT(TrajectoryOptimizer(config).informationGain(map, looking, {ref}), 1.0);
  TrajectoryOptimizer::Config no_occlusion = config;
  no_occlusion.occlusion = false;
  EXPECT_GT(TrajectoryOptimizer(no_occlusion).informationGain(*walled, looking, {ref}), 1.0);
}

// a -> b along y = -6, both ends looking along +x: the target (at +y) is outside the
// 90 degree field of view all the way.
struct LookingAwayCase {
  ViewPose a{Eigen::Vector3d(-3, -6, 1.5), 0.0};
  ViewPose b{Eigen::Vector3d(3, -6, 1.5), 0.0};
  std::vector<Eigen::Vector3d> initial_W{a.p_W, b.p_W};
};

TEST_F(TrajectoryOptimizerTest, OptimisedSegmentImprovesWithinTheBudgetAndIsFree) {
  TrajectoryOptimizer opt(config);
  const LookingAwayCase c;
  const std::vector<ReferenceView> refs{southFaceRef()};
  const auto r = opt.optimizeSegment(map, c.a, c.b, c.initial_W, refs);
  EXPECT_TRUE(r.improved) << r.message;
  EXPECT_EQ(r.ig_initial, 0.0);
  EXPECT_GT(r.ig, 0.5);
  EXPECT_NEAR(r.time_initial_s, 12.0, 1e-9);  // 6 m at 0.5 m/s, no turn
  EXPECT_NEAR(r.budget_s, 18.0, 1e-9);
  EXPECT_LE(r.time_s, r.budget_s + 1e-9);
  EXPECT_GT(r.evaluations, 0);
  EXPECT_LE(r.evaluations, config.max_evaluations + 20);  // one generation over at most
  ASSERT_GE(r.waypoints.size(), 2u);
  EXPECT_EQ(r.waypoints.front().p_W, c.a.p_W);
  EXPECT_EQ(r.waypoints.back().p_W, c.b.p_W);
  EXPECT_NEAR(angleDifference(r.waypoints.back().yaw_rad, c.b.yaw_rad), 0.0, 1e-12);
  EXPECT_TRUE(pathFree(config, map, r.waypoints));
  // The reported figures are those of the returned waypoints.
  EXPECT_NEAR(r.time_s, travelTime(r.waypoints, config.motion), 1e-9);
  EXPECT_NEAR(r.ig, opt.informationGain(map, r.waypoints, refs), 1e-9);
  EXPECT_GT(r.ig / r.time_s, r.ig_initial / r.time_initial_s);
}

TEST_F(TrajectoryOptimizerTest, AnInformativeInitialSegmentIsNeverMadeWorse) {
  TrajectoryOptimizer opt(config);
  // Both ends look at the target: the initial segment already scores.
  const ReferenceView ref = southFaceRef();
  const ViewPose a{Eigen::Vector3d(-2.5, -6, 1.5), yawToward({-2.5, -6, 1.5}, ref.target_W, 0)};
  const ViewPose b{Eigen::Vector3d(2.5, -6, 1.5), yawToward({2.5, -6, 1.5}, ref.target_W, 0)};
  const auto r = opt.optimizeSegment(map, a, b, {a.p_W, b.p_W}, {ref});
  EXPECT_GT(r.ig_initial, 0.0);
  EXPECT_GE(r.ig / r.time_s, r.ig_initial / r.time_initial_s);
  EXPECT_LE(r.time_s, r.budget_s + 1e-9);
  EXPECT_TRUE(pathFree(config, map, r.waypoints));
}

TEST_F(TrajectoryOptimizerTest, NoFeasibleCandidateKeepsTheInitialSegment) {
  // A budget of exactly the initial time: every other candidate is longer in the 4-D metric.
  TrajectoryOptimizer::Config tight = config;
  tight.budget_factor = 1.0;
  TrajectoryOptimizer opt(tight);
  // Along the block's south face (its occupied voxels end at y = -1.6), with a corner.
  const ViewPose a{Eigen::Vector3d(-2.5, -2.5, 1.5), M_PI / 2};
  const ViewPose b{Eigen::Vector3d(2.5, -2.5, 1.5), M_PI / 2};
  const std::vector<Eigen::Vector3d> initial{a.p_W, Eigen::Vector3d(0, -2.4, 1.5), b.p_W};
  ASSERT_TRUE(PathPlanner(tight.paths).isPathFree(map, initial));
  ReferenceView ref = southFaceRef();
  ref.target_W = Eigen::Vector3d(1.5, -1.5, 1.5);
  const auto r = opt.optimizeSegment(map, a, b, initial, {ref});
  EXPECT_FALSE(r.improved);
  EXPECT_NE(r.message.find("no feasible candidate"), std::string::npos) << r.message;
  EXPECT_DOUBLE_EQ(r.time_s, r.time_initial_s);
  EXPECT_DOUBLE_EQ(r.ig, r.ig_initial);
  // The waypoints are the initial polyline (its vertices and the control points' places on it).
  for (const Eigen::Vector3d& p : initial) {
    bool found = false;
    for (const ViewPose& q : r.waypoints) found = found || (q.p_W - p).norm() < 1e-12;
    EXPECT_TRUE(found);
  }
  EXPECT_NEAR(pathLength(r.waypoints), pathLength(initial), 1e-9);
}

TEST_F(TrajectoryOptimizerTest, BadInputGivesAMessageAndNoCrash) {
  TrajectoryOptimizer opt(config);
  const LookingAwayCase c;
  // No refs: nothing to gain, the initial segment kept.
  auto r = opt.optimizeSegment(map, c.a, c.b, c.initial_W, {});
  EXPECT_FALSE(r.improved);
  EXPECT_EQ(r.ig, 0.0);
  EXPECT_FALSE(r.message.empty());
  ASSERT_GE(r.waypoints.size(), 2u);
  EXPECT_NEAR(pathLength(r.waypoints), 6.0, 1e-9);
  // a not finite, an empty initial path, one that does not start at a: no segment.
  ViewPose nan_a = c.a;
  nan_a.p_W.x() = std::numeric_limits<double>::quiet_NaN();
  r = opt.optimizeSegment(map, nan_a, c.b, c.initial_W, {southFaceRef()});
  EXPECT_FALSE(r.improved);
  EXPECT_TRUE(r.waypoints.empty());
  EXPECT_NE(r.message.find("not finite"), std::string::npos) << r.message;
  ViewPose inf_yaw = c.b;
  inf_yaw.yaw_rad = std::numeric_limits<double>::infinity();
  EXPECT_TRUE(
      opt.optimizeSegment(map, c.a, inf_yaw, c.initial_W, {southFaceRef()}).waypoints.empty());
  r = opt.optimizeSegment(map, c.a, c.b, {}, {southFaceRef()});
  EXPECT_TRUE(r.waypoints.empty());
  EXPECT_NE(r.message.find("empty"), std::string::npos) << r.message;
  r = opt.optimizeSegment(map, c.a, c.b, {Eigen::Vector3d(0, 0, 9), c.b.p_W}, {southFaceRef()});
  EXPECT_TRUE(r.waypoints.empty());
  EXPECT_FALSE(r.message.empty());
  // a == b: a turn on the spot of zero length is handled (no division by zero).
  r = opt.optimizeSegment(map, c.a, c.a, {c.a.p_W}, {southFaceRef()});
  EXPECT_FALSE(r.improved);
  EXPECT_FALSE(r.message.empty());
}

TEST_F(TrajectoryOptimizerTest, SameSeedSameResult) {
  TrajectoryOptimizer opt(config);
  const LookingAwayCase c;
  const auto r1 = opt.optimizeSegment(map, c.a, c.b, c.initial_W, {southFaceRef()});
  const auto r2 = opt.optimizeSegment(map, c.a, c.b, c.initial_W, {southFaceRef()});
  ASSERT_EQ(r1.waypoints.size(), r2.waypoints.size());
  for (std::size_t i = 0; i < r1.waypoints.size(); ++i) {
    EXPECT_EQ(r1.waypoints[i].p_W, r2.waypoints[i].p_W);
    EXPECT_EQ(r1.waypoints[i].yaw_rad, r2.waypoints[i].yaw_rad);
  }
  EXPECT_EQ(r1.ig, r2.ig);
  EXPECT_EQ(r1.evaluations, r2.evaluations);
}

}  // namespace
}  // namespace planning
}  // namespace active_mvs
