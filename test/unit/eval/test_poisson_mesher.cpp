#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "active_mvs/eval/metrics.h"
#include "active_mvs/eval/poisson_mesher.h"

namespace active_mvs {
namespace eval {
namespace {

TEST(PoissonMesher, MeshesASampledSphereOntoTheSphere) {
  // 6000 oriented points on a sphere of radius 2 m, with 1 cm of noise.
  std::mt19937 rng(2);
  std::normal_distribution<float> g(0.f, 1.f);
  std::vector<Eigen::Vector3f> points, normals;
  for (int i = 0; i < 6000; ++i) {
    Eigen::Vector3f n(g(rng), g(rng), g(rng));
    n.normalize();
    points.push_back(Eigen::Vector3f(1, 2, 3) + n * (2.f + 0.01f * g(rng)));
    normals.push_back(n);
  }
  PoissonMesher::Config config;
  config.depth = 6;
  common::PlyData mesh;
  std::string why;
  ASSERT_TRUE(PoissonMesher(config).mesh(points, normals, &mesh, &why)) << why;
  ASSERT_GT(mesh.triangles.size(), 500u);
  double worst = 0.0;
  for (const auto& v : mesh.positions)
    worst = std::max(worst, std::abs((v - Eigen::Vector3f(1, 2, 3)).norm() - 2.0));
  EXPECT_LT(worst, 0.05);
  // Closed where the data is: completeness of the sample against the mesh is total.
  common::PlyData sample;
  sample.positions = points;
  ModelMetrics m;
  ASSERT_TRUE(evaluateModel(mesh, common::PlyData(), sample, EvalConfig(), &m, &why)) << why;
  EXPECT_GT(m.completeness_pct[0], 99.0);
}

TEST(PoissonMesher, TrimsTheSurfaceItInventsWhereThereIsNoData) {
  // A hemisphere of points: untrimmed, Poisson closes it; trimmed, no vertex lies far
  // below the equator.
  std::mt19937 rng(4);
  std::normal_distribution<float> g(0.f, 1.f);
  std::vector<Eigen::Vector3f> points, normals;
  while (points.size() < 4000) {
    Eigen::Vector3f n(g(rng), g(rng), g(rng));
    n.normalize();
    if (n.z() < 0.f) continue;
    points.push_back(n * 2.f);
    normals.push_back(n);
  }
  PoissonMesher::Config config;
  config.depth = 6;
  common::PlyData trimmed, closed;
  std::string why;
  ASSERT_TRUE(PoissonMesher(config).mesh(points, normals, &trimmed, &why)) << why;
  config.trim_distance_m = 0.0;
  ASSERT_TRUE(PoissonMesher(config).mesh(points, normals, &closed, &why)) << why;
  auto lowest = [](const common::PlyData& m) {
    float z = 1e9f;
    for (const auto& v : m.positions) z = std::min(z, v.z());
    return z;
  };
  EXPECT_LT(lowest(closed), -0.5f);
  EXPECT_GT(lowest(trimmed), -0.35f);
  EXPECT_LT(trimmed.triangles.size(), closed.triangles.size());
  // Every vertex kept lies within trim_distance_m of an input point (brute force).
  const float trim = 0.3f;
  std::size_t far = 0;
  for (const Eigen::Vector3f& v : trimmed.positions) {
    float best = std::numeric_limits<float>::infinity();
    for (const Eigen::Vector3f& p : points) best = std::min(best, (v - p).squaredNorm());
    far += !(std::sqrt(best) <= trim);
  }
  EXPECT_EQ(far, 0u) << "of " << trimmed.positions.size() << " vertices";
  // After compaction: every index is valid and every vertex is used by a triangle.
  for (const common::PlyData* m : {&trimmed, &closed}) {
    std::vector<int> uses(m->positions.size(), 0);
    bool in_range = true;
    for (const auto& t : m->triangles) {
      for (std::uint32_t i : t) {
        in_range = in_range && i < m->positions.size();
        if (i < m->positions.size()) ++uses[i];
      }
    }
    EXPECT_TRUE(in_range);
    EXPECT_EQ(std::count(uses.begin(), uses.end(), 0), 0) << "unused vertices";
  }
  // A trim so tight that no triangle keeps all three vertices: a failure, not an empty mesh.
  config.trim_distance_m = 1e-6;
  common::PlyData none;
  none.comments.push_back("untouched");
  EXPECT_FALSE(PoissonMesher(config).mesh(points, normals, &none, &why));
  EXPECT_NE(why.find("no triangle left"), std::string::npos) << why;
  EXPECT_EQ(none.comments, std::vector<std::string>({"untouched"}));  // output unchanged
}

TEST(PoissonMesher, BadInputIsRefused) {
  common::PlyData mesh;
  std::string why;
  PoissonMesher mesher{PoissonMesher::Config()};
  EXPECT_FALSE(mesher.mesh({{0, 0, 0}}, {}, &mesh, &why));
  EXPECT_NE(why.find("one normal per point"), std::string::npos) << why;
  EXPECT_FALSE(mesher.mesh({{0, 0, 0}, {NAN, 0, 0}}, {{0, 0, 1}, {0, 0, 1}}, &mesh, &why));
  EXPECT_NE(why.find("fewer than 10"), std::string::npos) << why;
  PoissonMesher::Config bad;
  bad.depth = 30;
  EXPECT_FALSE(PoissonMesher(bad).mesh({{0, 0, 0}}, {{0, 0, 1}}, &mesh, &why));
  EXPECT_NE(why.find("depth"), std::string::npos) << why;
}

}  // namespace
}  // namespace eval
}  // namespace active_mvs
