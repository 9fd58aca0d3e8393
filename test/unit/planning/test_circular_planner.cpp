#include <cmath>

#include <gtest/gtest.h>

#include "active_mvs/planning/circular_planner.h"

namespace active_mvs {
namespace planning {
namespace {

// The church scene's exploration box and target structure box.
const Eigen::AlignedBox3d kBox(Eigen::Vector3d(-32, -28, 0), Eigen::Vector3d(32, 28, 36));
const Eigen::AlignedBox3d kStructure(Eigen::Vector3d(-18, -14, 0), Eigen::Vector3d(18, 14, 30));

TEST(CircularPlanner, RingsAtTheHeightsInsideTheBoxAroundTheStructure) {
  CircularPlanner::Config config;
  CircularPlanner planner(config);
  const Eigen::Vector3d start(4, -26, 2);
  std::vector<ViewPose> path;
  std::string why;
  ASSERT_TRUE(planner.plan(kBox, start, &path, &why)) << why;
  ASSERT_GT(path.size(), 100u);
  EXPECT_EQ(path.front().p_W, start);
  int on_ring[2] = {0, 0};
  double min_clearance = 1e9;
  for (std::size_t i = 1; i < path.size(); ++i) {
    const Eigen::Vector3d& p = path[i].p_W;
    // Inside the box by the margin.
    EXPECT_GE(p.x(), kBox.min().x() + config.margin_m - 1e-9);
    EXPECT_LE(p.x(), kBox.max().x() - config.margin_m + 1e-9);
    EXPECT_GE(p.y(), kBox.min().y() + config.margin_m - 1e-9);
    EXPECT_LE(p.y(), kBox.max().y() - config.margin_m + 1e-9);
    // On one of the two rings (0.25 and 0.6 of 36 m).
    const bool low = std::abs(p.z() - 9.0) < 1e-9, high = std::abs(p.z() - 21.6) < 1e-9;
    EXPECT_TRUE(low || high) << "waypoint " << i << " at z = " << p.z();
    on_ring[high ? 1 : 0]++;
    // Looking at the centre.
    EXPECT_NEAR(std::remainder(path[i].yaw_rad - std::atan2(-p.y(), -p.x()), 2 * M_PI), 0.0, 1e-9);
    // Clearance from the structure's footprint (horizontal).
    const Eigen::Vector2d q = p.head<2>();
    const Eigen::Vector2d inside =
        q.cwiseMax(kStructure.min().head<2>()).cwiseMin(kStructure.max().head<2>());
    min_clearance = std::min(min_clearance, (q - inside).norm());
    // Spacing along a ring.
    if (i > 1 && std::abs(path[i - 1].p_W.z() - p.z()) < 1e-9) {
      EXPECT_LE((p - path[i - 1].p_W).norm(), config.spacing_m + 1e-6) << "waypoint " << i;
    }
  }
  EXPECT_GT(on_ring[0], 50);
  EXPECT_GT(on_ring[1], 50);
  EXPECT_GT(min_clearance, 7.0);
  // Each ring is flown once around: it ends where it began, and starts at the point of
  // the ring nearest the start.
  EXPECT_LT((path[1].p_W - path[on_ring[0]].p_W).norm(), 1e-6);
  EXPECT_LT((path[1].p_W.head<2>() - start.head<2>()).norm(), 3.0);
  // Two rings of about 190 m and the way up.
  const double length = CircularPlanner::pathLength(path);
  EXPECT_GT(length, 350.0);
  EXPECT_LT(length, 420.0);
}

TEST(CircularPlanner, AnEllipseWithSquarenessTwo) {
  CircularPlanner::Config config;
  config.squareness = 2.0;
  config.height_fractions = {0.5};
  std::vector<ViewPose> path;
  std::string why;
  ASSERT_TRUE(CircularPlanner(config).plan(kBox, Eigen::Vector3d(0, 0, 1), &path, &why)) << why;
  for (std::size_t i = 1; i < path.size(); ++i) {
    const Eigen::Vector3d& p = path[i].p_W;
    EXPECT_NEAR(std::pow(p.x() / 28.0, 2) + std::pow(p.y() / 24.0, 2), 1.0, 1e-6);
  }
  // Ramanujan's perimeter of the 28 x 24 m ellipse.
  EXPECT_NEAR(CircularPlanner::pathLength(path) - (path[1].p_W - path[0].p_W).norm(), 163.5, 1.0);
}

TEST(CircularPlanner, BadInputIsRefused) {
  std::vector<ViewPose> path;
  std::string why;
  CircularPlanner::Config config;
  config.height_fractions = {1.5};
  EXPECT_FALSE(CircularPlanner(config).plan(kBox, Eigen::Vector3d::Zero(), &path, &why));
  EXPECT_NE(why.find("height_fractions"), std::string::npos) << why;
  CircularPlanner planner{CircularPlanner::Config()};
  EXPECT_FALSE(planner.plan(Eigen::AlignedBox3d(), Eigen::Vector3d::Zero(), &path, &why));
  EXPECT_NE(why.find("empty"), std::string::npos) << why;
  const Eigen::AlignedBox3d tiny(Eigen::Vector3d(-5, -5, 0), Eigen::Vector3d(5, 5, 5));
  EXPECT_FALSE(planner.plan(tiny, Eigen::Vector3d::Zero(), &path, &why));
  EXPECT_NE(why.find("semi-axes"), std::string::npos) << why;
  EXPECT_FALSE(planner.plan(kBox, Eigen::Vector3d(NAN, 0, 0), &path, &why));
  EXPECT_NE(why.find("start"), std::string::npos) << why;
}

}  // namespace
}  // namespace planning
}  // namespace active_mvs
