#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <random>
#include <set>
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

TEST(PoissonMesher, CropMeshesOnlyTheBoxAtTheResolutionOfTheBox) {
  // A sphere of radius 2 m and, 80 m away, a patch of ground: without the crop the octree
  // spans 80 m and the sphere gets a few coarse cells; with it, the sphere alone is meshed.
  std::mt19937 rng(3);
  std::normal_distribution<float> g(0.f, 1.f);
  std::vector<Eigen::Vector3f> points, normals;
  for (int i = 0; i < 6000; ++i) {
    Eigen::Vector3f n(g(rng), g(rng), g(rng));
    n.normalize();
    points.push_back(n * 2.f);
    normals.push_back(n);
  }
  for (int i = 0; i < 400; ++i) {
    points.emplace_back(80.f + 0.1f * (i % 20), 0.1f * (i / 20), -2.f);
    normals.emplace_back(0.f, 0.f, 1.f);
  }
  PoissonMesher::Config config;
  config.depth = 7;
  common::PlyData whole, cropped;
  std::string why;
  ASSERT_TRUE(PoissonMesher(config).mesh(points, normals, &whole, &why)) << why;
  config.crop =
      Eigen::AlignedBox3f(Eigen::Vector3f::Constant(-3.f), Eigen::Vector3f::Constant(3.f));
  ASSERT_TRUE(PoissonMesher(config).mesh(points, normals, &cropped, &why)) << why;
  EXPECT_GT(cropped.triangles.size(), 4 * whole.triangles.size());
  for (const auto& v : cropped.positions)
    EXPECT_TRUE(config.crop.exteriorDistance(v) <= config.trim_distance_m + 1e-4) << v.transpose();
  // Nothing inside the box: no mesh, and a message.
  config.crop = Eigen::AlignedBox3f(Eigen::Vector3f(40, 40, 40), Eigen::Vector3f(41, 41, 41));
  EXPECT_FALSE(PoissonMesher(config).mesh(points, normals, &cropped, &why));
  EXPECT_NE(why.find("fewer than 10"), std::string::npos) << why;
}

namespace {

// The distance (m) from v to the nearest of the points, by brute force, in double as the trim.
double nearestPointM(const Eigen::Vector3f& v, const std::vector<Eigen::Vector3f>& points) {
  double best = std::numeric_limits<double>::infinity();
  for (const Eigen::Vector3f& p : points)
    best = std::min(best, (v.cast<double>() - p.cast<double>()).squaredNorm());
  return std::sqrt(best);
}

using Corners = std::array<float, 9>;  // a triangle's corner positions, in its order

Corners corners(const common::PlyData& m, const std::array<std::uint32_t, 3>& t) {
  Corners c;
  for (int k = 0; k < 3; ++k)
    for (int a = 0; a < 3; ++a) c[3 * k + a] = m.positions[t[k]][a];
  return c;
}

// The longest triangle edge (m) of a mesh with valid indices (0 for one without triangles).
double longestEdgeM(const common::PlyData& m) {
  double longest = 0.0;
  for (const auto& t : m.triangles) {
    if (t[0] >= m.positions.size() || t[1] >= m.positions.size() || t[2] >= m.positions.size())
      return std::numeric_limits<double>::infinity();
    for (int k = 0; k < 3; ++k)
      longest = std::max(
          longest, static_cast<double>((m.positions[t[k]] - m.positions[t[(k + 1) % 3]]).norm()));
  }
  return longest;
}

// 4000 oriented points on the upper half (z >= 0) of the sphere of radius 2 m at the origin.
struct OrientedPoints {
  std::vector<Eigen::Vector3f> points, normals;
};
const OrientedPoints& hemisphere() {
  static const OrientedPoints h = [] {
    OrientedPoints o;
    std::mt19937 rng(4);
    std::normal_distribution<float> g(0.f, 1.f);
    while (o.points.size() < 4000) {
      Eigen::Vector3f n(g(rng), g(rng), g(rng));
      n.normalize();
      if (n.z() < 0.f) continue;
      o.points.push_back(n * 2.f);
      o.normals.push_back(n);
    }
    return o;
  }();
  return h;
}

PoissonMesher::Config hemisphereConfig(double trim_distance_m) {
  PoissonMesher::Config config;
  config.depth = 6;
  config.trim_distance_m = trim_distance_m;
  return config;
}

// The hemisphere meshed without trimming (Poisson closes it), made once for the tests below.
const common::PlyData& untrimmedHemisphere() {
  static const common::PlyData closed = [] {
    common::PlyData m;
    std::string why;
    if (!PoissonMesher(hemisphereConfig(0.0))
             .mesh(hemisphere().points, hemisphere().normals, &m, &why))
      ADD_FAILURE() << why;
    return m;
  }();
  return closed;
}

}  // namespace

TEST(PoissonMesher, TrimsTheSurfaceItInventsWhereThereIsNoData) {
  // A hemisphere of points: untrimmed, Poisson closes it; trimmed, no vertex lies far
  // below the equator.
  const std::vector<Eigen::Vector3f>& points = hemisphere().points;
  const std::vector<Eigen::Vector3f>& normals = hemisphere().normals;
  const double trim_m = PoissonMesher::Config().trim_distance_m;  // the default trim
  ASSERT_GT(trim_m, 0.0);
  PoissonMesher::Config config = hemisphereConfig(trim_m);
  common::PlyData trimmed;
  std::string why;
  ASSERT_TRUE(PoissonMesher(config).mesh(points, normals, &trimmed, &why)) << why;
  const common::PlyData& closed = untrimmedHemisphere();
  ASSERT_FALSE(closed.triangles.empty());
  auto lowest = [](const common::PlyData& m) {
    float z = 1e9f;
    for (const auto& v : m.positions) z = std::min(z, v.z());
    return z;
  };
  EXPECT_LT(lowest(closed), -0.5f);
  EXPECT_GT(lowest(trimmed), -0.35f);
  EXPECT_LT(trimmed.triangles.size(), closed.triangles.size());
  // Every vertex kept lies within trim_distance_m of an input point (brute force).
  std::size_t far = 0;
  for (const Eigen::Vector3f& v : trimmed.positions) far += !(nearestPointM(v, points) <= trim_m);
  EXPECT_EQ(far, 0u) << "of " << trimmed.positions.size() << " vertices";
  // After compaction: every index is valid and every vertex is used by a triangle.
  for (const common::PlyData* m : {static_cast<const common::PlyData*>(&trimmed), &closed}) {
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

TEST(PoissonMesher, TrimCompactionDropsTheVerticesNoKeptTriangleUses) {
  // With the default trim, on this hemisphere every vertex kept keeps a triangle, so the
  // test above leaves compaction nothing to do. A trim near the vertex spacing (depth 6: cells of
  // about 7 cm) keeps vertices whose triangles all lose a corner: compaction must drop them and
  // renumber the triangles. The oracle is the untrimmed surface, trimmed here by brute force: the
  // triangles whose three corners lie within trim_m of a point, and the vertices those use.
  const std::vector<Eigen::Vector3f>& points = hemisphere().points;
  const double trim_m = 0.038;
  common::PlyData trimmed;
  std::string why;
  ASSERT_TRUE(
      PoissonMesher(hemisphereConfig(trim_m)).mesh(points, hemisphere().normals, &trimmed, &why))
      << why;
  const common::PlyData& closed = untrimmedHemisphere();
  ASSERT_FALSE(closed.triangles.empty());
  // The oracle's own triangles join neighbouring vertices: marching cubes over the 4.4 m box
  // (4 m, Poisson's scale 1.1) makes edges within one octree cell, 7 cm at depth 6 (12 cm
  // across) near the data, coarser where Poisson closes the hole (23 cm here). A
  // renumbering that mixed up the vertices would join far ones (metres).
  EXPECT_LT(longestEdgeM(closed), 0.5);

  std::vector<char> near(closed.positions.size(), 0), used(closed.positions.size(), 0);
  std::size_t on_the_edge = 0;
  for (std::size_t i = 0; i < closed.positions.size(); ++i) {
    const double d_m = nearestPointM(closed.positions[i], points);
    near[i] = d_m <= trim_m;
    on_the_edge += std::abs(d_m - trim_m) < 1e-6;
  }
  // No vertex so close to the trim that rounding could decide which side it falls (the
  // trim computes the same double distances, so they should agree to the last bit anyway).
  ASSERT_EQ(on_the_edge, 0u);
  std::multiset<Corners> expected;
  for (const auto& t : closed.triangles) {
    if (!(near[t[0]] && near[t[1]] && near[t[2]])) continue;
    expected.insert(corners(closed, t));
    used[t[0]] = used[t[1]] = used[t[2]] = 1;
  }
  const auto n_near = static_cast<std::size_t>(std::count(near.begin(), near.end(), 1));
  const auto n_used = static_cast<std::size_t>(std::count(used.begin(), used.end(), 1));
  ASSERT_GT(expected.size(), 1000u);  // a surface is left ...
  ASSERT_GT(n_near, n_used + 100);    // ... and many near vertices lose every triangle

  EXPECT_EQ(trimmed.positions.size(), n_used);  // those are dropped, no other
  ASSERT_EQ(trimmed.triangles.size(), expected.size());
  std::size_t bad_index = 0, unexpected = 0;
  std::vector<int> uses(trimmed.positions.size(), 0);
  for (const auto& t : trimmed.triangles) {
    bool in_range = true;
    for (std::uint32_t i : t) {
      in_range = in_range && i < trimmed.positions.size();
      if (i < trimmed.positions.size()) ++uses[i];
    }
    if (!in_range) {
      ++bad_index;
      continue;
    }
    // Renumbered right: the same corners as a triangle of the untrimmed surface.
    const auto it = expected.find(corners(trimmed, t));
    if (it == expected.end()) {
      ++unexpected;
    } else {
      expected.erase(it);
    }
  }
  EXPECT_EQ(bad_index, 0u);
  EXPECT_EQ(unexpected, 0u) << "of " << trimmed.triangles.size() << " triangles";
  EXPECT_EQ(std::count(uses.begin(), uses.end(), 0), 0) << "unused vertices";
  EXPECT_LT(longestEdgeM(trimmed), 0.15);  // near the data: depth-6 cells only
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
