// Unit tests of the explore-then-exploit baselines (issue 12) on the synthetic block world:
// the candidate views are free and see what they list, the NBV score prefers a view of the
// unreconstructed face, Sub-Cov's marginal gains are submodular and its tour keeps its
// budget, and bad input (no model, no budget) gives a clear answer.
#include <cmath>
#include <set>

#include <gtest/gtest.h>

#include "active_mvs/planning/baseline_planners.h"
#include "active_mvs/planning/rng.h"
#include "box_world.h"

namespace active_mvs {
namespace planning {
namespace {

ViewCandidates::Config smallCandidates() {
  ViewCandidates::Config c;
  c.camera = test::smallViewCamera();
  c.clearance.radius_m = 0.5;
  c.clearance.min_altitude_m = 0.8;
  c.grid_spacing_m = 1.0;
  c.plane_spacing_m = 1.0;
  c.above_model_m = 2.0;
  c.min_distance_m = 2.0;
  c.max_distance_m = 7.0;
  return c;
}

// Samples on the block's four walls and roof (4 x 3 x 3 m at the origin), 0.5 m apart, a
// little outside the faces; the faces in `poor` have confidence 0, the others 10.
std::vector<ModelSample> blockSamples(const std::set<std::string>& poor) {
  std::vector<ModelSample> out;
  auto add = [&](const std::string& face, const Eigen::Vector3d& p, const Eigen::Vector3d& n) {
    ModelSample s;
    s.p_W = p + 0.05 * n;
    s.n_W = n;
    s.confidence = poor.count(face) ? 0.0 : 10.0;
    out.push_back(s);
  };
  for (double z = 0.25; z < 3.0; z += 0.5) {
    for (double x = -1.75; x < 2.0; x += 0.5) {
      add("south", Eigen::Vector3d(x, -1.5, z), -Eigen::Vector3d::UnitY());
      add("north", Eigen::Vector3d(x, 1.5, z), Eigen::Vector3d::UnitY());
    }
    for (double y = -1.25; y < 1.5; y += 0.5) {
      add("west", Eigen::Vector3d(-2, y, z), -Eigen::Vector3d::UnitX());
      add("east", Eigen::Vector3d(2, y, z), Eigen::Vector3d::UnitX());
    }
  }
  for (double x = -1.75; x < 2.0; x += 0.5)
    for (double y = -1.25; y < 1.5; y += 0.5)
      add("roof", Eigen::Vector3d(x, y, 3.0), Eigen::Vector3d::UnitZ());
  return out;
}

// The poses of the ring flight that built blockRingMap (every heading of its look-arounds).
std::vector<ViewPose> ringPoses() {
  std::vector<ViewPose> out;
  for (int k = 0; k < 12; ++k) {
    const double a = 2.0 * M_PI * k / 12;
    for (int j = 0; j < 4; ++j)
      out.push_back({Eigen::Vector3d(6.0 * std::cos(a), 6.0 * std::sin(a), 1.5), M_PI / 2 * j});
  }
  return out;
}

TEST(ViewCandidates, AreFreeAndSeeWhatTheyList) {
  const ViewCandidates::Config config = smallCandidates();
  const ViewCandidates candidates(config);
  const volumetric::VolumetricMap& map = test::blockRingMap();
  const auto samples = blockSamples({});
  const auto views = candidates.generate(map, samples);
  ASSERT_GT(views.size(), 20u);
  const test::BoxWorld world = test::blockWorld();
  for (const auto& v : views) {
    EXPECT_TRUE(config.clearance.isFree(map, v.q.p_W));
    EXPECT_FALSE(world.inside(v.q.p_W, 0.4));
    ASSERT_GE(static_cast<int>(v.samples.size()), config.min_seen_samples);
    for (int i : v.samples) {
      const ModelSample& s = samples[static_cast<std::size_t>(i)];
      const Eigen::Vector3d d = v.q.p_W - s.p_W;
      EXPECT_GE(d.norm(), config.min_distance_m - 1e-9);
      EXPECT_LE(d.norm(), config.max_distance_m + 1e-9);
      EXPECT_GE(s.n_W.dot(d.normalized()), std::cos(config.max_incidence_rad) - 1e-9);
      EXPECT_TRUE(config.camera.inFrustum(v.q, s.p_W));
    }
    // seenFrom agrees with generate.
    EXPECT_EQ(candidates.seenFrom(map, samples, v.q), v.samples);
  }
  // No view sees a face from behind: the north face from the south side.
  for (const auto& v : views) {
    if (v.q.p_W.y() > -2.0) continue;
    for (int i : v.samples) EXPECT_LT(samples[static_cast<std::size_t>(i)].n_W.y(), 0.5);
  }
  EXPECT_TRUE(candidates.generate(map, {}).empty());
}

TEST(CapturePass, IsSidewaysAtTheViewsHeading) {
  const ViewPose q{Eigen::Vector3d(1, 2, 3), M_PI / 2};  // looking north: the pass runs west-east
  const auto pass = capturePass(q, 2.0);
  ASSERT_EQ(pass.size(), 3u);
  EXPECT_NEAR((pass.front().p_W - pass.back().p_W).norm(), 2.0, 1e-9);
  EXPECT_NEAR(pass.front().p_W.y(), 2.0, 1e-9);
  EXPECT_NEAR(pass.back().p_W.y(), 2.0, 1e-9);
  EXPECT_NEAR((pass[1].p_W - q.p_W).norm(), 0.0, 1e-12);
  for (const auto& p : pass) EXPECT_DOUBLE_EQ(p.yaw_rad, q.yaw_rad);
  EXPECT_EQ(capturePass(q, 0.0).size(), 1u);
}

NbvPlanner::Config smallNbv() {
  NbvPlanner::Config c;
  c.candidates = smallCandidates();
  c.good_min_distance_m = 3.0;
  c.good_max_distance_m = 5.0;
  c.min_score_m2 = 0.5;
  c.sample_spacing_m = 0.5;
  return c;
}

TEST(Nbv, PrefersAViewOfTheUnreconstructedFace) {
  const NbvPlanner planner(smallNbv());
  const volumetric::VolumetricMap& map = test::blockRingMap();
  for (const std::string face : {"south", "east", "north"}) {
    const auto samples = blockSamples({face});
    const NbvPlanner::Choice c = planner.next(map, samples, ringPoses(), {});
    ASSERT_TRUE(c.ok) << face << ": " << c.message;
    const Eigen::Vector3d look(std::cos(c.q.yaw_rad), std::sin(c.q.yaw_rad), 0.0);
    Eigen::Vector3d outward = Eigen::Vector3d::Zero();
    if (face == "south") outward = -Eigen::Vector3d::UnitY();
    if (face == "east") outward = Eigen::Vector3d::UnitX();
    if (face == "north") outward = Eigen::Vector3d::UnitY();
    // In front of the face, looking at it.
    EXPECT_GT(c.q.p_W.dot(outward), 1.5) << face << " view at " << c.q.p_W.transpose();
    EXPECT_LT(look.dot(outward), -0.5) << face << " yaw " << c.q.yaw_rad;
    EXPECT_GT(c.score_m2, 0.5);
    EXPECT_GE(c.overlap, smallNbv().min_overlap);
  }
}

TEST(Nbv, ScoreWeighsTheViewingAngleAndTheDistanceBand) {
  const NbvPlanner planner(smallNbv());
  ModelSample s;
  s.p_W = Eigen::Vector3d(0, -1.5, 1.5);
  s.n_W = -Eigen::Vector3d::UnitY();
  const std::vector<ModelSample> samples{s};
  const ViewPose face_on{Eigen::Vector3d(0, -5.5, 1.5), M_PI / 2};      // 4 m, in the good band
  const ViewPose oblique{Eigen::Vector3d(2.83, -4.33, 1.5), M_PI / 2};  // 4 m at 45 degrees
  const ViewPose far{Eigen::Vector3d(0, -7.5, 1.5), M_PI / 2};          // 6 m, half weight
  const double area = 0.25;
  EXPECT_NEAR(planner.score(samples, {0}, face_on), area, 1e-9);
  EXPECT_NEAR(planner.score(samples, {0}, oblique), area * std::cos(M_PI / 4), 1e-3);
  EXPECT_NEAR(planner.score(samples, {0}, far), area * 0.5, 1e-9);
  // A well-reconstructed sample scores nothing.
  ModelSample good = s;
  good.confidence = 5.0;
  EXPECT_EQ(planner.score({good}, {0}, face_on), 0.0);
}

TEST(Nbv, StopsWhenNothingIsPoorAndSkipsVisitedViews) {
  const NbvPlanner planner(smallNbv());
  const volumetric::VolumetricMap& map = test::blockRingMap();
  const NbvPlanner::Choice none = planner.next(map, blockSamples({}), ringPoses(), {});
  EXPECT_FALSE(none.ok);
  EXPECT_NE(none.message.find("no poorly reconstructed"), std::string::npos) << none.message;
  EXPECT_FALSE(planner.next(map, {}, ringPoses(), {}).ok);
  // Without any past pose nothing overlaps: no candidate.
  const NbvPlanner::Choice alone = planner.next(map, blockSamples({"south"}), {}, {});
  EXPECT_FALSE(alone.ok);
  EXPECT_NE(alone.message.find("no candidate view"), std::string::npos) << alone.message;
  // The best view, once visited, is not chosen again.
  const auto samples = blockSamples({"south"});
  const NbvPlanner::Choice first = planner.next(map, samples, ringPoses(), {});
  ASSERT_TRUE(first.ok);
  const NbvPlanner::Choice second = planner.next(map, samples, ringPoses(), {first.q});
  ASSERT_TRUE(second.ok) << second.message;
  EXPECT_TRUE((second.q.p_W - first.q.p_W).norm() >= smallNbv().visited_radius_m ||
              std::abs(angleDifference(second.q.yaw_rad, first.q.yaw_rad)) >=
                  smallNbv().visited_yaw_rad);
  EXPECT_LE(second.score_m2, first.score_m2);
}

TEST(Nbv, APatchSeenByMaxLooksFlownViewsStopsCounting) {
  NbvPlanner::Config config = smallNbv();
  config.max_looks = 2;
  const NbvPlanner planner(config);
  const volumetric::VolumetricMap& map = test::blockRingMap();
  const auto samples = blockSamples({"south"});
  const NbvPlanner::Choice first = planner.next(map, samples, ringPoses(), {});
  ASSERT_TRUE(first.ok);
  EXPECT_EQ(first.exhausted, 0u);
  // Two flown views that saw the whole south face: nothing poor is left to look at.
  const ViewPose a{Eigen::Vector3d(-1.5, -6, 1.5), M_PI / 2},
      b{Eigen::Vector3d(1.5, -6, 1.5), M_PI / 2};
  const NbvPlanner::Choice after = planner.next(map, samples, ringPoses(), {a, b});
  EXPECT_GT(after.exhausted, 0u) << after.message;
  EXPECT_LT(after.score_m2, first.score_m2) << after.message;
}

TEST(HemisphereCoverage, CoversTheBinsAroundTheViewingDirection) {
  const HemisphereCoverage h(32, 25.0 * M_PI / 180.0);
  EXPECT_EQ(h.bins(), 32);
  const Eigen::Vector3d n = Eigen::Vector3d::UnitY();
  const std::uint64_t along = h.mask(n, n);
  EXPECT_GT(__builtin_popcountll(along), 0);
  EXPECT_LT(__builtin_popcountll(along), 16);
  EXPECT_EQ(h.mask(n, -n), 0u);  // from behind the surface
  // Directions 90 degrees apart cover disjoint bins (the disc is 25 degrees).
  const Eigen::Vector3d a = Eigen::Vector3d(1, 1, 0).normalized();
  const Eigen::Vector3d b = Eigen::Vector3d(-1, 1, 0).normalized();
  EXPECT_EQ(h.mask(n, a) & h.mask(n, b), 0u);
}

SubCovPlanner::Config smallSubCov(double budget_s) {
  SubCovPlanner::Config c;
  c.candidates = smallCandidates();
  c.budget_s = budget_s;
  c.sample_spacing_m = 0.5;
  c.gtsp_iterations = 50;
  return c;
}

TEST(SubCov, MarginalGainsAreSubmodular) {
  const SubCovPlanner planner(smallSubCov(300));
  const volumetric::VolumetricMap& map = test::blockRingMap();
  const auto samples = blockSamples({});
  const auto views = ViewCandidates(smallCandidates()).generate(map, samples);
  const auto fp = planner.footprints(samples, views);
  ASSERT_GT(fp.size(), 20u);
  // Along the greedy order the gains never increase.
  std::vector<double> gains;
  const auto order = planner.greedyOrder(samples, fp, {}, &gains);
  ASSERT_GT(order.size(), 3u);
  for (std::size_t k = 1; k < gains.size(); ++k) EXPECT_LE(gains[k], gains[k - 1] + 1e-12);
  // And for random sets A within B, a view adds no more to B than to A.
  Rng rng(7);
  const int n = static_cast<int>(fp.size());
  for (int trial = 0; trial < 50; ++trial) {
    std::vector<int> a, b;
    for (int k = 0; k < 6; ++k) {
      const int v = static_cast<int>(rng.next() % static_cast<std::uint64_t>(n));
      a.push_back(v);
      b.push_back(v);
    }
    for (int k = 0; k < 10; ++k)
      b.push_back(static_cast<int>(rng.next() % static_cast<std::uint64_t>(n)));
    const int v = static_cast<int>(rng.next() % static_cast<std::uint64_t>(n));
    auto with = [](std::vector<int> s, int x) {
      s.push_back(x);
      return s;
    };
    const double gain_a =
        planner.coverage(samples, fp, with(a, v)) - planner.coverage(samples, fp, a);
    const double gain_b =
        planner.coverage(samples, fp, with(b, v)) - planner.coverage(samples, fp, b);
    EXPECT_GE(gain_a, gain_b - 1e-9);
    EXPECT_GE(gain_b, -1e-12);
  }
}

TEST(SubCov, TourKeepsItsBudgetAndCoversMoreWithMore) {
  const volumetric::VolumetricMap& map = test::blockRingMap();
  const auto samples = blockSamples({});
  const ViewPose start{Eigen::Vector3d(0, -6, 1.5), M_PI / 2};
  double last_cov = 0.0;
  for (double budget : {40.0, 120.0, 400.0}) {
    const SubCovPlanner planner(smallSubCov(budget));
    const SubCovPlanner::Tour tour = planner.plan(map, samples, start);
    ASSERT_TRUE(tour.ok) << tour.message;
    EXPECT_LE(tour.cost_s, budget + 1e-9);
    EXPECT_NEAR(planner.tourCost(start, tour.views,
                                 [&] {
                                   std::vector<int> o(tour.views.size());
                                   for (std::size_t k = 0; k < o.size(); ++k)
                                     o[k] = static_cast<int>(k);
                                   return o;
                                 }()),
                tour.cost_s, 1e-6);
    EXPECT_GE(tour.coverage_m2, last_cov - 1e-9) << "budget " << budget;
    EXPECT_LE(tour.coverage_m2, tour.total_coverage_m2 + 1e-9);
    last_cov = tour.coverage_m2;
  }
  // The largest budget sees every face of the block (walls and roof).
  const SubCovPlanner planner(smallSubCov(400));
  const SubCovPlanner::Tour tour = planner.plan(map, samples, start);
  std::set<int> faces;
  ViewCandidates candidates(smallCandidates());
  for (const ViewPose& q : tour.views)
    for (int i : candidates.seenFrom(map, samples, q)) {
      const Eigen::Vector3d& n = samples[static_cast<std::size_t>(i)].n_W;
      faces.insert(n.x() > 0.5 ? 0 : n.x() < -0.5 ? 1 : n.y() > 0.5 ? 2 : n.y() < -0.5 ? 3 : 4);
    }
  EXPECT_EQ(faces.size(), 5u);
}

TEST(SubCov, BadInputGivesAClearAnswer) {
  const volumetric::VolumetricMap& map = test::blockRingMap();
  const ViewPose start{Eigen::Vector3d(0, -6, 1.5), M_PI / 2};
  const SubCovPlanner::Tour empty = SubCovPlanner(smallSubCov(100)).plan(map, {}, start);
  EXPECT_FALSE(empty.ok);
  EXPECT_NE(empty.message.find("no surface samples"), std::string::npos);
  // A budget below one capture (2 m at 0.5 m/s = 4 s) fits no view.
  const SubCovPlanner::Tour tiny =
      SubCovPlanner(smallSubCov(1.0)).plan(map, blockSamples({}), start);
  EXPECT_FALSE(tiny.ok);
  EXPECT_NE(tiny.message.find("budget"), std::string::npos) << tiny.message;
  EXPECT_THROW(SubCovPlanner(smallSubCov(-1.0)), std::invalid_argument);
  NbvPlanner::Config bad = smallNbv();
  bad.good_max_distance_m = 100.0;
  EXPECT_THROW(NbvPlanner{bad}, std::invalid_argument);
}

TEST(ModelSamples, ThinToOnePerCellAndSkipBadPoints) {
  TargetSurfaceExtractor::Result r;
  for (int k = 0; k < 10; ++k) {
    r.points_W.emplace_back(0.05 * k, 0.0, 0.0);  // all in one 1 m cell
    r.normals_W.emplace_back(0.0, 0.0, 2.0);
    r.point_confidence.push_back(k);
  }
  r.points_W.emplace_back(5.0, 0.0, 0.0);
  r.normals_W.emplace_back(std::nan(""), 0.0, 0.0);
  r.point_confidence.push_back(1.0);
  r.points_W.emplace_back(3.0, 0.0, 0.0);
  r.normals_W.emplace_back(1.0, 0.0, 0.0);
  r.point_confidence.push_back(2.0);
  const auto s = modelSamples(r, 1.0);
  ASSERT_EQ(s.size(), 2u);
  EXPECT_EQ(s[0].confidence, 0.0);
  EXPECT_NEAR(s[0].n_W.norm(), 1.0, 1e-12);
  EXPECT_EQ(s[1].p_W.x(), 3.0);
}

TEST(ModelSamples, DropTheGroundBelowItsTop) {
  TargetSurfaceExtractor::Result r;
  // Ground (normal up, below 0.4 m), a wall's foot (normal sideways, below 0.4 m) and a flat
  // roof (normal up, high).
  for (const auto& pn : {std::make_pair(Eigen::Vector3d(0, 0, 0.1), Eigen::Vector3d(0, 0.1, 1)),
                         std::make_pair(Eigen::Vector3d(2, 0, 0.2), Eigen::Vector3d(1, 0, 0.1)),
                         std::make_pair(Eigen::Vector3d(4, 0, 6.0), Eigen::Vector3d(0, 0, 1))}) {
    r.points_W.push_back(pn.first);
    r.normals_W.push_back(pn.second);
    r.point_confidence.push_back(1.0);
  }
  EXPECT_EQ(modelSamples(r, 1.0).size(), 3u);  // by default nothing is ground
  const auto s = modelSamples(r, 1.0, 0.4);
  ASSERT_EQ(s.size(), 2u);
  EXPECT_EQ(s[0].p_W.x(), 2.0);
  EXPECT_EQ(s[1].p_W.x(), 4.0);
}

}  // namespace
}  // namespace planning
}  // namespace active_mvs
