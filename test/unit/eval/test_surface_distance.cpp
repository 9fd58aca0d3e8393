#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "active_mvs/eval/surface_distance.h"

namespace active_mvs {
namespace eval {
namespace {

/// Brute force: the minimum over a fine barycentric grid, an upper bound converging to
/// the true distance.
double sampledTriangleDistance(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                               const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  double best = 1e300;
  const int n = 300;
  for (int i = 0; i <= n; ++i) {
    for (int j = 0; i + j <= n; ++j) {
      const Eigen::Vector3d q = a + (b - a) * (double(i) / n) + (c - a) * (double(j) / n);
      best = std::min(best, (q - p).norm());
    }
  }
  return best;
}

TEST(ClosestPointOnTriangle, AgreesWithDenseSamplingInEveryRegion) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-2.0, 2.0);
  for (int trial = 0; trial < 60; ++trial) {
    const Eigen::Vector3d a(u(rng), u(rng), u(rng)), b(u(rng), u(rng), u(rng)),
        c(u(rng), u(rng), u(rng));
    const Eigen::Vector3d p(2 * u(rng), 2 * u(rng), 2 * u(rng));
    const double exact = (closestPointOnTriangle(p, a, b, c) - p).norm();
    const double sampled = sampledTriangleDistance(p, a, b, c);
    EXPECT_LE(exact, sampled + 1e-12);
    const double edge = std::max({(b - a).norm(), (c - b).norm(), (a - c).norm()});
    EXPECT_NEAR(exact, sampled, 2.0 * edge / 300.0) << "trial " << trial;
  }
}

TEST(ClosestPointOnTriangle, FaceEdgeVertexAndDegenerateCases) {
  const Eigen::Vector3d a(0, 0, 0), b(1, 0, 0), c(0, 1, 0);
  EXPECT_TRUE(
      closestPointOnTriangle({0.2, 0.2, 3}, a, b, c).isApprox(Eigen::Vector3d(0.2, 0.2, 0)));
  EXPECT_TRUE(closestPointOnTriangle({-1, -1, 0}, a, b, c).isApprox(a));
  EXPECT_TRUE(closestPointOnTriangle({0.5, -2, 0}, a, b, c).isApprox(Eigen::Vector3d(0.5, 0, 0)));
  EXPECT_TRUE(closestPointOnTriangle({1, 1, 0}, a, b, c).isApprox(Eigen::Vector3d(0.5, 0.5, 0)));
  // Collinear and point triangles.
  const Eigen::Vector3d q = closestPointOnTriangle({0.5, 1, 0}, a, b, Eigen::Vector3d(2, 0, 0));
  EXPECT_NEAR((q - Eigen::Vector3d(0.5, 0, 0)).norm(), 0.0, 1e-12);
  EXPECT_TRUE(closestPointOnTriangle({3, 3, 3}, a, a, a).isApprox(a));
}

TEST(SurfaceDistance, GridSearchEqualsBruteForceForMeshesAndPoints) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(-3.f, 3.f), small(-0.4f, 0.4f);
  std::vector<Eigen::Vector3f> positions;
  std::vector<std::array<std::uint32_t, 3>> triangles;
  for (int t = 0; t < 40; ++t) {
    const Eigen::Vector3f centre(u(rng), u(rng), u(rng));
    for (int k = 0; k < 3; ++k)
      positions.push_back(centre +
                          Eigen::Vector3f(small(rng), small(rng), small(rng)) * (1 + t % 5));
    triangles.push_back({3u * t, 3u * t + 1, 3u * t + 2});
  }
  // One huge triangle (larger than many cells) as in the ground-truth meshes.
  positions.push_back({-10, -10, -1});
  positions.push_back({10, -10, -1});
  positions.push_back({0, 10, 2});
  triangles.push_back({120, 121, 122});
  const SurfaceDistance mesh = SurfaceDistance::fromMesh(positions, triangles, 0.3);
  const SurfaceDistance points = SurfaceDistance::fromPoints(positions, 0.3);
  EXPECT_EQ(mesh.primitiveCount(), 41u);
  for (int q = 0; q < 300; ++q) {
    const Eigen::Vector3d p(2 * u(rng), 2 * u(rng), 2 * u(rng));
    double brute_mesh = 1e300, brute_points = 1e300;
    for (const auto& t : triangles) {
      brute_mesh = std::min(brute_mesh, (closestPointOnTriangle(p, positions[t[0]].cast<double>(),
                                                                positions[t[1]].cast<double>(),
                                                                positions[t[2]].cast<double>()) -
                                         p)
                                            .norm());
    }
    for (const auto& v : positions)
      brute_points = std::min(brute_points, (v.cast<double>() - p).norm());
    EXPECT_NEAR(mesh.distance(p), brute_mesh, 1e-9) << "query " << q;
    EXPECT_NEAR(points.distance(p), brute_points, 1e-9) << "query " << q;
  }
}

TEST(SurfaceDistance, MaxDistanceEmptyAndNonFinite) {
  const SurfaceDistance points = SurfaceDistance::fromPoints({{0, 0, 0}}, 0.1);
  EXPECT_NEAR(points.distance({0.3, 0.4, 0}), 0.5, 1e-12);
  EXPECT_TRUE(std::isinf(points.distance({3, 4, 0}, 1.0)));
  EXPECT_NEAR(points.distance({3, 4, 0}), 5.0, 1e-9);  // far queries still exact
  EXPECT_TRUE(std::isinf(points.distance({NAN, 0, 0})));
  const SurfaceDistance none = SurfaceDistance::fromPoints({{NAN, 0, 0}}, 0.1);
  EXPECT_TRUE(none.empty());
  EXPECT_TRUE(std::isinf(none.distance({0, 0, 0})));
  const std::vector<double> d = points.distances({{1, 0, 0}, {0, 2, 0}, {0, 0, 3}}, 10.0, 2);
  ASSERT_EQ(d.size(), 3u);
  EXPECT_NEAR(d[2], 3.0, 1e-9);
}

}  // namespace
}  // namespace eval
}  // namespace active_mvs
