#include <algorithm>
#include <cmath>
#include <limits>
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

TEST(SurfaceDistance, SearchEqualsBruteForceForMeshesAndPoints) {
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

using Triangles = std::vector<std::array<std::uint32_t, 3>>;
constexpr double kInf = std::numeric_limits<double>::infinity();

/// Brute force: the minimum over every triangle (point) of its distance computed by a
/// structure holding that one primitive, so that the value is rounded as the tree's; and,
/// independently, a plain minimum over closestPointOnTriangle (agrees to rounding).
struct BruteForce {
  std::vector<SurfaceDistance> singles_mesh, singles_points;
  const std::vector<Eigen::Vector3f>& v;
  const Triangles& tris;
  BruteForce(const std::vector<Eigen::Vector3f>& v_in, const Triangles& t_in)
      : v(v_in), tris(t_in) {
    for (const auto& t : tris) singles_mesh.push_back(SurfaceDistance::fromMesh(v, {t}));
    for (const auto& q : v) singles_points.push_back(SurfaceDistance::fromPoints({q}));
  }
  static double min(const std::vector<SurfaceDistance>& singles, const Eigen::Vector3d& p) {
    double best = kInf;
    for (const SurfaceDistance& s : singles) best = std::min(best, s.distance(p));
    return best;
  }
  double mesh(const Eigen::Vector3d& p) const { return min(singles_mesh, p); }
  double points(const Eigen::Vector3d& p) const { return min(singles_points, p); }
  double plainMesh(const Eigen::Vector3d& p) const {
    double best = kInf;
    for (const auto& t : tris) {
      const Eigen::Vector3d a = v[t[0]].cast<double>(), b = v[t[1]].cast<double>(),
                            c = v[t[2]].cast<double>();
      best = std::min(best, (closestPointOnTriangle(p, a, b, c) - p).norm());
    }
    return best;
  }
};

/// A hemisphere of radius r: a fan at the pole and rings of quads.
void dome(double r, int rings, int sectors, std::vector<Eigen::Vector3f>* v, Triangles* t) {
  v->emplace_back(0.f, 0.f, static_cast<float>(r));
  for (int i = 1; i <= rings; ++i) {
    const double theta = 0.5 * M_PI * i / rings;
    for (int j = 0; j < sectors; ++j) {
      const double phi = 2.0 * M_PI * j / sectors;
      v->emplace_back(static_cast<float>(r * std::sin(theta) * std::cos(phi)),
                      static_cast<float>(r * std::sin(theta) * std::sin(phi)),
                      static_cast<float>(r * std::cos(theta)));
    }
  }
  auto at = [&](int ring, int j) {
    return static_cast<std::uint32_t>(1 + (ring - 1) * sectors + (j % sectors));
  };
  for (int j = 0; j < sectors; ++j) t->push_back({0u, at(1, j), at(1, j + 1)});
  for (int i = 1; i < rings; ++i) {
    for (int j = 0; j < sectors; ++j) {
      t->push_back({at(i, j), at(i + 1, j), at(i + 1, j + 1)});
      t->push_back({at(i, j), at(i + 1, j + 1), at(i, j + 1)});
    }
  }
}

/// A 30 x 20 x 12 m box of 12 triangles, offset from the origin.
void box(std::vector<Eigen::Vector3f>* v, Triangles* t) {
  for (int k = 0; k < 8; ++k)
    v->emplace_back((k & 1) ? 130.f : 100.f, (k & 2) ? -30.f : -50.f, (k & 4) ? 12.f : 0.f);
  const int faces[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4},
                           {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& f : faces) {
    t->push_back({std::uint32_t(f[0]), std::uint32_t(f[1]), std::uint32_t(f[2])});
    t->push_back({std::uint32_t(f[0]), std::uint32_t(f[2]), std::uint32_t(f[3])});
  }
}

/// Triangles of every size and shape: tiny, huge, slivers, collinear and point triangles,
/// repeated ones, an index out of range and a non-finite vertex (both ignored).
void soup(std::mt19937* rng, std::vector<Eigen::Vector3f>* v, Triangles* t) {
  std::uniform_real_distribution<float> u(-20.f, 20.f), unit(-1.f, 1.f);
  std::uniform_real_distribution<double> log_size(-3.0, 1.5);
  for (int i = 0; i < 1500; ++i) {
    const Eigen::Vector3f centre(u(*rng), u(*rng), 0.3f * u(*rng));
    const float size = static_cast<float>(std::pow(10.0, log_size(*rng)));
    const auto first = static_cast<std::uint32_t>(v->size());
    Eigen::Vector3f a = centre + size * Eigen::Vector3f(unit(*rng), unit(*rng), unit(*rng));
    Eigen::Vector3f b = centre + size * Eigen::Vector3f(unit(*rng), unit(*rng), unit(*rng));
    Eigen::Vector3f c = centre + size * Eigen::Vector3f(unit(*rng), unit(*rng), unit(*rng));
    if (i % 50 == 1) c = a + 0.3f * (b - a);                    // collinear
    if (i % 50 == 2) b = c = a;                                 // a point
    if (i % 50 == 3) c = a + 1e-4f * (c - a) + 0.5f * (b - a);  // a sliver
    v->push_back(a);
    v->push_back(b);
    v->push_back(c);
    t->push_back({first, first + 1, first + 2});
    if (i % 100 == 4) t->push_back({first, first + 1, first + 2});  // twice
  }
}

/// Query points near, on and far from the surface.
std::vector<Eigen::Vector3d> queries(std::mt19937* rng, const std::vector<Eigen::Vector3f>& v,
                                     const Triangles& tris, int count) {
  std::uniform_real_distribution<double> u01(0.0, 1.0), unit(-1.0, 1.0);
  std::uniform_int_distribution<std::size_t> pick(0, tris.size() - 1);
  Eigen::Vector3d lo = v[0].cast<double>(), hi = lo;
  for (const auto& q : v) {
    lo = lo.cwiseMin(q.cast<double>());
    hi = hi.cwiseMax(q.cast<double>());
  }
  const double diag = (hi - lo).norm();
  std::vector<Eigen::Vector3d> out;
  for (int k = 0; k < count; ++k) {
    const auto& t = tris[pick(*rng)];
    double s = u01(*rng), r = u01(*rng);
    if (s + r > 1.0) s = 1.0 - s, r = 1.0 - r;
    const Eigen::Vector3d a = v[t[0]].cast<double>(), b = v[t[1]].cast<double>(),
                          c = v[t[2]].cast<double>();
    const Eigen::Vector3d on = a + s * (b - a) + r * (c - a);
    const Eigen::Vector3d dir = Eigen::Vector3d(unit(*rng), unit(*rng), unit(*rng));
    switch (k % 5) {
      case 0:
        out.push_back(on);
        break;  // on a triangle
      case 1:
        out.push_back(k % 10 == 1 ? a : on + 1e-3 * dir);
        break;  // a vertex, or 1 mm
      case 2:
        out.push_back(on + 0.2 * dir);
        break;  // near
      case 3:   // in the box
        out.push_back(lo +
                      (hi - lo).cwiseProduct(Eigen::Vector3d(u01(*rng), u01(*rng), u01(*rng))));
        break;
      default:
        out.push_back(0.5 * (lo + hi) + (1.0 + 5.0 * u01(*rng)) * diag * dir);
        break;
    }
  }
  return out;
}

/// distance(), distance() with caps and distances() against brute force, bit for bit.
void expectExact(const std::vector<Eigen::Vector3f>& v, const Triangles& tris, int count,
                 std::uint32_t seed, const char* what) {
  std::mt19937 rng(seed);
  const SurfaceDistance mesh = SurfaceDistance::fromMesh(v, tris);
  const SurfaceDistance points = SurfaceDistance::fromPoints(v);
  const BruteForce bf(v, tris);
  const std::vector<Eigen::Vector3d> qs = queries(&rng, v, tris, count);
  std::vector<Eigen::Vector3f> qf;
  std::vector<double> want_mesh, want_points;
  for (std::size_t k = 0; k < qs.size(); ++k) {
    // Through float, as distances() takes them.
    qf.push_back(qs[k].cast<float>());
    const Eigen::Vector3d p = qf.back().cast<double>();
    const double brute = bf.mesh(p), brute_points = bf.points(p);
    ASSERT_NEAR(brute, bf.plainMesh(p), 1e-9 * (1.0 + brute)) << what << " query " << k;
    want_mesh.push_back(brute);
    want_points.push_back(brute_points);
    ASSERT_EQ(mesh.distance(p), brute) << what << " query " << k;
    ASSERT_EQ(points.distance(p), brute_points) << what << " query " << k;
    for (double cap : {0.0, 0.05, 0.5 * brute, brute, 2.0 * brute + 0.1}) {
      ASSERT_EQ(mesh.distance(p, cap), brute <= cap ? brute : kInf)
          << what << " query " << k << " cap " << cap;
      ASSERT_EQ(points.distance(p, cap), brute_points <= cap ? brute_points : kInf)
          << what << " query " << k << " cap " << cap;
    }
  }
  for (double cap : {kInf, 1.0}) {
    std::size_t last_done = 0, calls = 0;
    const std::vector<double> got = mesh.distances(
        qf, cap, 2,
        [&](std::size_t done, std::size_t total) {
          EXPECT_EQ(total, qf.size());
          EXPECT_GE(done, last_done);
          last_done = done;
          ++calls;
        },
        0.05);
    EXPECT_GE(calls, 1u);
    EXPECT_EQ(last_done, qf.size());
    const std::vector<double> got_points = points.distances(qf, cap, 3);
    ASSERT_EQ(got.size(), qf.size());
    for (std::size_t k = 0; k < qf.size(); ++k) {
      ASSERT_EQ(got[k], want_mesh[k] <= cap ? want_mesh[k] : kInf) << what << " point " << k;
      ASSERT_EQ(got_points[k], want_points[k] <= cap ? want_points[k] : kInf)
          << what << " point " << k;
    }
  }
}

TEST(SurfaceDistanceTree, DomeOfSmallTrianglesIsExact) {
  std::vector<Eigen::Vector3f> v;
  Triangles t;
  dome(10.0, 40, 160, &v, &t);
  ASSERT_EQ(t.size(), 160u + 39u * 320u);
  expectExact(v, t, 600, 21, "dome");
}

TEST(SurfaceDistanceTree, BoxOfLargeTrianglesIsExact) {
  std::vector<Eigen::Vector3f> v;
  Triangles t;
  box(&v, &t);
  expectExact(v, t, 3000, 22, "box");
}

TEST(SurfaceDistanceTree, TriangleSoupIsExact) {
  std::mt19937 rng(23);
  std::vector<Eigen::Vector3f> v;
  Triangles t;
  soup(&rng, &v, &t);
  expectExact(v, t, 1000, 24, "soup");
  // Broken triangles are ignored, as documented.
  Triangles broken = t;
  broken.push_back({0u, 1u, static_cast<std::uint32_t>(v.size())});
  std::vector<Eigen::Vector3f> v_nan = v;
  v_nan.push_back({NAN, 0.f, 0.f});
  broken.push_back({0u, 1u, static_cast<std::uint32_t>(v.size())});
  const SurfaceDistance mesh = SurfaceDistance::fromMesh(v_nan, broken);
  EXPECT_EQ(mesh.primitiveCount(), t.size());
}

TEST(SurfaceDistanceTree, CoincidentAndSkewedPrimitivesStayExact) {
  // All centroids at one point (no axis to split), and points spaced geometrically along a
  // line (a skewed tree): the tree's fallbacks.
  std::vector<Eigen::Vector3f> v;
  Triangles t;
  for (int i = 0; i < 300; ++i) {
    const auto first = static_cast<std::uint32_t>(v.size());
    const float s = 0.01f * (1 + i % 7);
    v.push_back({-s, -s, 0.f});
    v.push_back({2 * s, -s, 0.f});
    v.push_back({-s, 2 * s, 0.f});
    t.push_back({first, first + 1, first + 2});
  }
  expectExact(v, t, 500, 25, "coincident");
  std::vector<Eigen::Vector3f> line;
  Triangles line_tris;
  for (int i = 0; i < 600; ++i) {
    const float x = static_cast<float>(std::pow(1.05, i) * 1e-6);
    const auto first = static_cast<std::uint32_t>(line.size());
    line.push_back({x, 0.f, 0.f});
    line.push_back({x, 1e-3f * x + 1e-7f, 0.f});
    line.push_back({x, 0.f, 1e-3f * x + 1e-7f});
    line_tris.push_back({first, first + 1, first + 2});
  }
  expectExact(line, line_tris, 500, 26, "skewed");
}

TEST(SurfaceDistanceTree, ProgressIsReportedAndTheEmptyCaseAnswersInfinity) {
  const SurfaceDistance none = SurfaceDistance::fromMesh({}, {});
  std::size_t reported = 0;
  const std::vector<double> d =
      none.distances({{0, 0, 0}, {1, 1, 1}}, 10.0, 2, [&](std::size_t done, std::size_t total) {
        EXPECT_EQ(total, 2u);
        reported = done;
      });
  EXPECT_EQ(reported, 2u);
  ASSERT_EQ(d.size(), 2u);
  EXPECT_TRUE(std::isinf(d[0]) && std::isinf(d[1]));
  const SurfaceDistance one = SurfaceDistance::fromPoints({{1, 2, 3}});
  EXPECT_EQ(one.nodeCount(), 1u);
  EXPECT_EQ(one.distance({1, 2, 3}), 0.0);
  EXPECT_TRUE(std::isinf(one.distance({1, 2, 4}, -1.0)));
}

}  // namespace
}  // namespace eval
}  // namespace active_mvs
