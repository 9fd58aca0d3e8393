// Unit tests of the target surface extraction (PAPER.md V.B) on synthetic surfel boxes: a
// low-weight patch and a hole are found as targets, normals face the viewers, cluster sizes
// are bounded, bad input and bad configuration are rejected.
#include <cmath>
#include <functional>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "active_mvs/planning/target_surface.h"

namespace active_mvs {
namespace planning {
namespace {

using Extractor = TargetSurfaceExtractor;

const Eigen::Vector3d kCentre(0.0, 0.0, 2.0);
constexpr double kHalf_m = 2.0;  // a 4 m box
constexpr double kSpacing_m = 0.08;

/// Surfels on the six faces of the box (outward normals: seen from outside; inward: seen
/// from inside, as a room), weight from weight(p) (< 0: no surfel there).
std::vector<surfel::Surfel> box(bool outward,
                                const std::function<double(const Eigen::Vector3d&)>& weight) {
  std::vector<surfel::Surfel> out;
  const int n = static_cast<int>(std::round(2.0 * kHalf_m / kSpacing_m));
  for (int axis = 0; axis < 3; ++axis) {
    for (int sign = -1; sign <= 1; sign += 2) {
      for (int i = 0; i < n; ++i) {
        for (int j = 0; j < n; ++j) {
          Eigen::Vector3d local = Eigen::Vector3d::Zero();
          local[axis] = sign * kHalf_m;
          local[(axis + 1) % 3] = -kHalf_m + (i + 0.5) * kSpacing_m;
          local[(axis + 2) % 3] = -kHalf_m + (j + 0.5) * kSpacing_m;
          const Eigen::Vector3d p = kCentre + local;
          const double w = weight(p);
          if (w < 0.0) continue;
          Eigen::Vector3d normal = Eigen::Vector3d::Zero();
          normal[axis] = outward ? sign : -sign;
          surfel::Surfel s;
          s.p_W = p.cast<float>();
          s.n_W = normal.cast<float>();
          s.weight = static_cast<float>(w);
          s.radius_m = static_cast<float>(kSpacing_m);
          out.push_back(s);
        }
      }
    }
  }
  return out;
}

bool inSquare(const Eigen::Vector3d& p, const Eigen::Vector3d& centre, double half_m) {
  return ((p - centre).cwiseAbs().array() <= half_m + 1e-9).all();
}

// A 1.5 m square of weight 1 (seen once) on the +x face; the rest at the cap, 30.
const Eigen::Vector3d kPatch = kCentre + Eigen::Vector3d(kHalf_m, 0.0, 0.0);
std::vector<surfel::Surfel> boxWithWeakPatch() {
  return box(true, [](const Eigen::Vector3d& p) { return inSquare(p, kPatch, 0.75) ? 1.0 : 30.0; });
}

// No surfel in a 1 m square of the +y face.
const Eigen::Vector3d kHole = kCentre + Eigen::Vector3d(0.0, kHalf_m, 0.0);
std::vector<surfel::Surfel> boxWithHole() {
  return box(true, [](const Eigen::Vector3d& p) { return inSquare(p, kHole, 0.5) ? -1.0 : 30.0; });
}

TEST(TargetSurface, WeakPatchIsTheOnlyTarget) {
  const Extractor::Result r = Extractor(Extractor::Config()).extract(boxWithWeakPatch());
  ASSERT_TRUE(r.ok) << r.message;
  ASSERT_FALSE(r.targets.empty());
  EXPECT_LT((r.clusters[r.targets.front()].mean_W - kPatch).norm(), 1.0);
  EXPECT_LT(r.clusters[r.targets.front()].confidence, 3.0);
  for (int t : r.targets) {
    EXPECT_LT((r.clusters[t].mean_W - kPatch).norm(), 1.2)
        << "target at " << r.clusters[t].mean_W.transpose();
  }
  // The rest of the box is confident, and covered by clusters.
  std::size_t points = 0;
  for (const TargetSurface& c : r.clusters) points += c.points;
  EXPECT_GT(points, 0.8 * r.surface_points);
  EXPECT_GT(r.clusters.size(), r.targets.size() + 6);
}

TEST(TargetSurface, HoleIsClosedAndIsATarget) {
  const Extractor::Result r = Extractor(Extractor::Config()).extract(boxWithHole());
  ASSERT_TRUE(r.ok) << r.message;
  // Poisson closes the hole and trimming keeps it: surface points at its centre, with no
  // surfel near (confidence 0).
  int centre_points = 0;
  for (std::size_t i = 0; i < r.points_W.size(); ++i) {
    if (inSquare(r.points_W[i], kHole, 0.25)) {
      ++centre_points;
      EXPECT_EQ(r.point_confidence[i], 0.0);
    }
  }
  EXPECT_GT(centre_points, 0);
  ASSERT_FALSE(r.targets.empty());
  const TargetSurface& worst = r.clusters[r.targets.front()];
  EXPECT_LT((worst.mean_W - kHole).norm(), 1.0) << worst.mean_W.transpose();
  EXPECT_EQ(worst.confidence, 0.0);
  EXPECT_GT(worst.normal_W.y(), 0.7);  // out of the +y face (Poisson closes it with a dent)
  for (int t : r.targets) EXPECT_LT((r.clusters[t].mean_W - kHole).norm(), 1.2);
}

TEST(TargetSurface, NormalsPointTowardTheViewers) {
  for (bool outward : {true, false}) {
    const Extractor::Result r =
        Extractor(Extractor::Config()).extract(box(outward, [](const Eigen::Vector3d&) {
          return 30.0;
        }));
    ASSERT_TRUE(r.ok) << r.message;
    ASSERT_GT(r.clusters.size(), 6u);
    EXPECT_TRUE(r.targets.empty());
    for (const TargetSurface& c : r.clusters) {
      EXPECT_NEAR(c.normal_W.norm(), 1.0, 1e-9);
      const double out = c.normal_W.dot((c.mean_W - kCentre).normalized());
      if (outward)
        EXPECT_GT(out, 0.5) << "outward box, cluster at " << c.mean_W.transpose();
      else
        EXPECT_LT(out, -0.5) << "inward box, cluster at " << c.mean_W.transpose();
    }
  }
}

TEST(TargetSurface, ClusterRadiusIsBounded) {
  for (double radius_m : {0.5, 1.0}) {
    Extractor::Config config;
    config.cluster_radius_m = radius_m;
    const Extractor::Result r = Extractor(config).extract(boxWithWeakPatch());
    ASSERT_TRUE(r.ok) << r.message;
    double largest = 0.0;
    for (const TargetSurface& c : r.clusters) {
      EXPECT_LE(c.radius_m, radius_m + 1e-9);
      EXPECT_GE(c.points, static_cast<std::size_t>(config.min_cluster_points));
      largest = std::max(largest, c.radius_m);
    }
    // A 4 m face is split into several patches, which fill their bound.
    EXPECT_GT(r.clusters.size(), 6u * 4u);
    EXPECT_GT(largest, 0.6 * radius_m);
  }
}

TEST(TargetSurface, DeterministicAndSkipsNonFiniteSurfels) {
  const Extractor extractor{Extractor::Config()};
  std::vector<surfel::Surfel> surfels = boxWithWeakPatch();
  const Extractor::Result a = extractor.extract(surfels);
  surfel::Surfel bad;
  bad.p_W.x() = std::numeric_limits<float>::quiet_NaN();
  surfels.push_back(bad);
  bad = surfel::Surfel();
  bad.n_W.y() = std::numeric_limits<float>::infinity();
  surfels.push_back(bad);
  bad = surfel::Surfel();
  bad.weight = std::numeric_limits<float>::quiet_NaN();
  surfels.push_back(bad);
  const Extractor::Result b = extractor.extract(surfels);
  ASSERT_TRUE(a.ok && b.ok) << a.message << " / " << b.message;
  EXPECT_EQ(b.surfels_in, a.surfels_in + 3);
  EXPECT_EQ(b.surfels_valid, a.surfels_valid);
  ASSERT_EQ(a.clusters.size(), b.clusters.size());
  EXPECT_EQ(a.targets, b.targets);
  for (std::size_t i = 0; i < a.clusters.size(); ++i) {
    EXPECT_EQ(a.clusters[i].mean_W, b.clusters[i].mean_W);
    EXPECT_EQ(a.clusters[i].confidence, b.clusters[i].confidence);
    EXPECT_EQ(a.clusters[i].points, b.clusters[i].points);
  }
}

TEST(TargetSurface, TwoSlabsFindTheSameHole) {
  Extractor::Config two;
  two.poisson_tiles = 2;
  const Extractor::Result a = Extractor(Extractor::Config()).extract(boxWithHole());
  const Extractor::Result c = Extractor(two).extract(boxWithHole());
  ASSERT_TRUE(a.ok && c.ok) << a.message << " / " << c.message;
  ASSERT_FALSE(c.targets.empty());
  EXPECT_LT((c.clusters[c.targets.front()].mean_W - kHole).norm(), 1.0);
  EXPECT_NEAR(static_cast<double>(c.surface_points), static_cast<double>(a.surface_points),
              0.05 * a.surface_points);
}

TEST(TargetSurface, OnlyTheBoxIsSearched) {
  Extractor::Config config;
  config.box_min_W = Eigen::Vector3d(-3.0, -3.0, 1.5);  // the bottom face is 1.5 m below
  config.box_max_W = Eigen::Vector3d(3.0, 3.0, 10.0);
  const Extractor::Result r = Extractor(config).extract(boxWithHole());
  ASSERT_TRUE(r.ok) << r.message;
  EXPECT_LT(r.surfels_used, Extractor(Extractor::Config()).extract(boxWithHole()).surfels_used);
  for (const Eigen::Vector3d& p : r.points_W) EXPECT_GE(p.z(), 1.5);
  ASSERT_FALSE(r.targets.empty());
  EXPECT_LT((r.clusters[r.targets.front()].mean_W - kHole).norm(), 1.0);
}

TEST(TargetSurface, BadInputGivesAMessageNotAThrow) {
  const Extractor extractor{Extractor::Config()};
  Extractor::Result r;
  ASSERT_NO_THROW(r = extractor.extract({}));
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.message.find("min_surfels"), std::string::npos) << r.message;

  std::vector<surfel::Surfel> nan(200);
  for (surfel::Surfel& s : nan) s.p_W.setConstant(std::numeric_limits<float>::quiet_NaN());
  ASSERT_NO_THROW(r = extractor.extract(nan));
  EXPECT_FALSE(r.ok);
  EXPECT_EQ(r.surfels_in, 200u);
  EXPECT_EQ(r.surfels_valid, 0u);
  EXPECT_FALSE(r.message.empty());

  std::vector<surfel::Surfel> few = boxWithWeakPatch();
  few.resize(20);
  ASSERT_NO_THROW(r = extractor.extract(few));
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.message.find("min_surfels"), std::string::npos) << r.message;
  EXPECT_TRUE(r.clusters.empty());
  EXPECT_TRUE(r.targets.empty());
}

TEST(TargetSurface, ConfigRejectsBadFieldsByName) {
  EXPECT_TRUE(Extractor::Config().isValid(nullptr));
  using Config = Extractor::Config;
  const std::vector<std::pair<std::string, std::function<void(Config*)>>> bad = {
      {"box_min_W", [](Config* c) { c->box_min_W.x() = c->box_max_W.x() = 1.0; }},
      {"downsample_voxel_m", [](Config* c) { c->downsample_voxel_m = 0.0; }},
      {"poisson_cell_m", [](Config* c) { c->poisson_cell_m = std::nan(""); }},
      {"max_poisson_depth", [](Config* c) { c->max_poisson_depth = 13; }},
      {"poisson_point_weight", [](Config* c) { c->poisson_point_weight = -1.0; }},
      {"poisson_samples_per_node", [](Config* c) { c->poisson_samples_per_node = 0.5; }},
      {"trim_distance_m", [](Config* c) { c->trim_distance_m = 0.0; }},
      {"sample_spacing_m", [](Config* c) { c->sample_spacing_m = 0.001; }},
      {"neighbour_radius_m", [](Config* c) { c->neighbour_radius_m = -0.2; }},
      {"cluster_radius_m",
       [](Config* c) { c->cluster_radius_m = std::numeric_limits<double>::infinity(); }},
      {"cluster_normal_deg", [](Config* c) { c->cluster_normal_deg = 0.0; }},
      {"min_cluster_points", [](Config* c) { c->min_cluster_points = 0; }},
      {"confidence_threshold", [](Config* c) { c->confidence_threshold = -3.0; }},
      {"min_surfels", [](Config* c) { c->min_surfels = 5; }},
      {"poisson_tiles", [](Config* c) { c->poisson_tiles = 0; }},
  };
  for (const auto& [field, spoil] : bad) {
    Config c;
    spoil(&c);
    std::string why;
    EXPECT_FALSE(c.isValid(&why)) << field;
    EXPECT_FALSE(c.isValid(nullptr)) << field;
    EXPECT_NE(why.find(field), std::string::npos) << field << ": " << why;
    try {
      Extractor e(c);
      ADD_FAILURE() << field << " accepted by the constructor";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
    }
  }
}

}  // namespace
}  // namespace planning
}  // namespace active_mvs
