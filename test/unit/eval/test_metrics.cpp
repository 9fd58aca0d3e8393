#include <cmath>

#include <gtest/gtest.h>

#include "active_mvs/eval/metrics.h"

namespace active_mvs {
namespace eval {
namespace {

/// A 4 x 4 m square in the plane z = 0, as two triangles.
common::PlyData squareMesh() {
  common::PlyData m;
  m.positions = {{0, 0, 0}, {4, 0, 0}, {4, 4, 0}, {0, 4, 0}};
  m.triangles = {{0, 1, 2}, {0, 2, 3}};
  return m;
}

/// Points on a grid over [0, x_max] x [0, 4] at height z.
common::PlyData grid(double x_max, double z, double step) {
  common::PlyData p;
  const int nx = static_cast<int>(std::lround(x_max / step)),
            ny = static_cast<int>(std::lround(4.0 / step));
  for (int i = 0; i < nx; ++i) {
    for (int j = 0; j < ny; ++j)
      p.positions.emplace_back(static_cast<float>((i + 0.5) * step),
                               static_cast<float>((j + 0.5) * step), static_cast<float>(z));
  }
  return p;
}

TEST(Metrics, AShiftedCopyHasTheShiftAsAccuracyAndIsCompleteAboveIt) {
  const common::PlyData gt_mesh = squareMesh();
  const common::PlyData gt_points = grid(4.0, 0.0, 0.05);
  const common::PlyData model = grid(4.0, 0.03, 0.05);  // 3 cm above the truth
  ModelMetrics m;
  std::string why;
  ASSERT_TRUE(evaluateModel(model, gt_mesh, gt_points, EvalConfig(), &m, &why)) << why;
  EXPECT_NEAR(m.accuracy_mean_m, 0.03, 1e-6);
  EXPECT_NEAR(m.accuracy_median_m, 0.03, 1e-6);
  ASSERT_EQ(m.completeness_pct.size(), 3u);
  EXPECT_NEAR(m.completeness_pct[0], 100.0, 1e-9);  // 5 cm
  EXPECT_NEAR(m.precision_pct[0], 100.0, 1e-9);
  EvalConfig tight;
  tight.thresholds_m = {0.02};
  ASSERT_TRUE(evaluateModel(model, gt_mesh, gt_points, tight, &m, &why)) << why;
  EXPECT_NEAR(m.completeness_pct[0], 0.0, 1e-9);
  EXPECT_NEAR(m.fscore_pct[0], 0.0, 1e-9);
}

TEST(Metrics, HalfAModelIsHalfCompleteAndOutliersCostAccuracy) {
  const common::PlyData gt_mesh = squareMesh();
  const common::PlyData gt_points = grid(4.0, 0.0, 0.04);  // columns at x = 0.02 + 0.04 k
  common::PlyData model = grid(2.0, 0.0, 0.05);            // the left half, exact, to x = 1.975
  ModelMetrics m;
  std::string why;
  ASSERT_TRUE(evaluateModel(model, gt_mesh, gt_points, EvalConfig(), &m, &why)) << why;
  EXPECT_NEAR(m.accuracy_mean_m, 0.0, 1e-6);
  // Ground truth within 5 cm of the half: the 50 of 100 columns with x < 2, and of the
  // column at x = 2.02 those within 5 cm of a model point (the model's rows are 5 cm
  // apart); within 15 cm: the 53 columns with x < 2.125 (2.10 is 12.5 cm from x = 1.975).
  EXPECT_GT(m.completeness_pct[0], 50.0);
  EXPECT_LT(m.completeness_pct[0], 51.0);
  EXPECT_NEAR(m.completeness_pct[2], 53.0, 1e-9);
  // One outlier 1 m above among n exact points.
  const std::size_t n = model.positions.size();
  model.positions.emplace_back(1.0f, 1.0f, 1.0f);
  ASSERT_TRUE(evaluateModel(model, gt_mesh, gt_points, EvalConfig(), &m, &why)) << why;
  EXPECT_NEAR(m.accuracy_mean_m, 1.0 / (n + 1), 1e-6);
  EXPECT_NEAR(m.precision_pct[0], 100.0 * n / (n + 1), 1e-6);
}

TEST(Metrics, AMeshModelIsMeasuredByItsSurface) {
  // The model is the truth's own square, 2 cm up, as a mesh of two triangles: its four
  // vertices alone would say little, its sampled surface says 2 cm; completeness goes to
  // its triangles, not to its vertices.
  common::PlyData model = squareMesh();
  for (auto& p : model.positions) p.z() = 0.02f;
  EvalConfig config;
  config.model_sample_spacing_m = 0.05;
  ModelMetrics m;
  std::string why;
  ASSERT_TRUE(evaluateModel(model, squareMesh(), grid(4.0, 0.0, 0.05), config, &m, &why)) << why;
  EXPECT_GT(m.model_points, 5000u);
  EXPECT_NEAR(m.accuracy_mean_m, 0.02, 1e-6);
  EXPECT_NEAR(m.completeness_pct[0], 100.0, 1e-9);
}

TEST(Metrics, TheGroundAndFarPointsAreCroppedBeforeTheAccuracy) {
  // The truth: a 4 x 4 m wall standing on the ground (x-z plane at y = 0, z in [0, 4]).
  common::PlyData wall;
  wall.positions = {{0, 0, 0}, {4, 0, 0}, {4, 0, 4}, {0, 0, 4}};
  wall.triangles = {{0, 1, 2}, {0, 2, 3}};
  common::PlyData wall_points;
  for (int i = 0; i < 40; ++i)
    for (int j = 0; j < 40; ++j)
      wall_points.positions.emplace_back(0.05f + 0.1f * i, 0.f, 0.05f + 0.1f * j);
  // The model: the wall exactly, plus the ground in front of it (y in (0.5, 4]) and a
  // point 10 m away.
  common::PlyData model = wall_points;
  const std::size_t on_wall = model.positions.size();
  for (int i = 0; i < 40; ++i)
    for (int j = 1; j <= 8; ++j) model.positions.emplace_back(0.05f + 0.1f * i, 0.5f * j, 0.f);
  model.positions.emplace_back(2.f, -12.f, 2.f);
  ModelMetrics m;
  std::string why;
  ASSERT_TRUE(evaluateModel(model, wall, wall_points, EvalConfig(), &m, &why)) << why;
  EXPECT_EQ(m.model_points, on_wall);
  EXPECT_EQ(m.cropped_points, 40u * 8u + 1u);
  EXPECT_NEAR(m.accuracy_mean_m, 0.0, 1e-6);
  EvalConfig no_crop;
  no_crop.crop_margin_m = -1.0;
  ASSERT_TRUE(evaluateModel(model, wall, wall_points, no_crop, &m, &why)) << why;
  EXPECT_EQ(m.cropped_points, 0u);
  EXPECT_GT(m.accuracy_mean_m, 0.3);
}

TEST(Metrics, CroppingAtItsBoundaries) {
  // The truth: the 4 x 4 m wall x in [0, 4], y = 0, z in [0, 4]; its box grown by the 2 m
  // margin is x in [-2, 6], y in [-2, 2], z in [-2, 6]; the ground is z = 0, band 0.15 m.
  common::PlyData wall;
  wall.positions = {{0, 0, 0}, {4, 0, 0}, {4, 0, 4}, {0, 0, 4}};
  wall.triangles = {{0, 1, 2}, {0, 2, 3}};
  common::PlyData wall_points;
  for (int i = 0; i < 40; ++i)
    for (int j = 0; j < 40; ++j)
      wall_points.positions.emplace_back(0.05f + 0.1f * i, 0.f, 0.05f + 0.1f * j);
  common::PlyData model;
  model.positions = {
      // Kept, with their distances to the wall:
      {2.f, -1.99f, 2.f},   // inside the margin in front: 1.99
      {2.f, 1.99f, 2.f},    // ... behind: 1.99
      {5.99f, 0.f, 2.f},    // ... beside: 1.99
      {2.f, 0.1f, 0.05f},   // ground, in the band, near the wall: 0.1
      {2.f, 1.0f, 0.16f},   // just above the band: 1.0
      {2.f, 0.05f, -0.1f},  // just below the ground, near the wall's foot: sqrt(0.0125)
      // Cropped:
      {2.f, -2.01f, 2.f},  // outside the margin in front
      {6.01f, 0.f, 2.f},   // ... beside
      {2.f, 0.f, -2.01f},  // ... below
      {2.f, 0.2f, 0.05f},  // ground, in the band, 0.2 m from the wall
      {2.f, 1.0f, 0.14f},  // ground, in the band, 1 m from the wall
  };
  ModelMetrics m;
  std::string why;
  ASSERT_TRUE(evaluateModel(model, wall, wall_points, EvalConfig(), &m, &why)) << why;
  EXPECT_EQ(m.model_points, 6u);
  EXPECT_EQ(m.cropped_points, 5u);
  EXPECT_NEAR(m.accuracy_mean_m, (3 * 1.99 + 0.1 + 1.0 + std::sqrt(0.0125)) / 6.0, 1e-5);
  // Everything cropped is an error, not a perfect (empty) accuracy.
  common::PlyData away;
  away.positions = {{2.f, -2.5f, 2.f}, {9.f, 0.f, 2.f}, {2.f, 3.f, 0.05f}};
  EXPECT_FALSE(evaluateModel(away, wall, wall_points, EvalConfig(), &m, &why));
  EXPECT_NE(why.find("all cropped"), std::string::npos) << why;
}

TEST(Metrics, BadInputIsRefusedWithAReason) {
  ModelMetrics m;
  std::string why;
  EXPECT_FALSE(
      evaluateModel(common::PlyData(), squareMesh(), grid(4, 0, 0.1), EvalConfig(), &m, &why));
  EXPECT_NE(why.find("model is empty"), std::string::npos) << why;
  EXPECT_FALSE(
      evaluateModel(grid(4, 0, 0.1), squareMesh(), common::PlyData(), EvalConfig(), &m, &why));
  EXPECT_NE(why.find("ground-truth sample"), std::string::npos) << why;
  EvalConfig bad;
  bad.thresholds_m = {0.05, -1.0};
  EXPECT_FALSE(evaluateModel(grid(4, 0, 0.1), squareMesh(), grid(4, 0, 0.1), bad, &m, &why));
  EXPECT_NE(why.find("thresholds_m"), std::string::npos) << why;
  common::PlyData nan_model;
  nan_model.positions.emplace_back(NAN, 0.f, 0.f);
  EXPECT_FALSE(evaluateModel(nan_model, squareMesh(), grid(4, 0, 0.1), EvalConfig(), &m, &why));
  EXPECT_NE(why.find("no finite point"), std::string::npos) << why;
}

TEST(Metrics, JsonAndKeyValuesNameTheThresholdsInCentimetres) {
  ModelMetrics m;
  std::string why;
  ASSERT_TRUE(
      evaluateModel(grid(4, 0.01, 0.1), squareMesh(), grid(4, 0, 0.1), EvalConfig(), &m, &why));
  const std::string json = toJson(m);
  EXPECT_NE(json.find("\"completeness_5cm_pct\": 100"), std::string::npos) << json;
  EXPECT_NE(json.find("\"completeness_15cm_pct\""), std::string::npos) << json;
  EXPECT_NE(json.find("\"accuracy_mean_m\": 0.01"), std::string::npos) << json;
  const std::string kv = toKeyValues(m);
  EXPECT_NE(kv.find("completeness_10cm_pct=100"), std::string::npos) << kv;
}

}  // namespace
}  // namespace eval
}  // namespace active_mvs
