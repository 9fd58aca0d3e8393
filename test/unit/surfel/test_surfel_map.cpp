#include <algorithm>
#include <cmath>
#include <fstream>
#include <iterator>
#include <limits>

#include <gtest/gtest.h>

#include "active_mvs/surfel/surfel_map.h"
#include "active_mvs/surfel/synthetic_frames.h"

namespace c = active_mvs::common;
namespace s = active_mvs::surfel;

namespace {

// A wall in the plane y = 0 (x in [-10, 10], z in [0, 8]), its normal towards -y.
std::vector<s::SyntheticRect> wall() {
  s::SyntheticRect r;
  r.origin_W = Eigen::Vector3d(-10, 0, 0);
  r.axis_u_W = Eigen::Vector3d(20, 0, 0);
  r.axis_v_W = Eigen::Vector3d(0, 0, 8);
  return {r};
}

c::PinholeCamera smallCamera() { return c::PinholeCamera::fromHorizontalFov(160, 120, M_PI / 2); }

// A view of the wall from 6 m, shifted sideways by dx_m.
s::DepthFrame wallView(double dx_m, std::uint32_t id, double sigma_rel = 0.0) {
  const c::Transform T = s::lookAt(Eigen::Vector3d(dx_m, -6, 4), Eigen::Vector3d(dx_m * 0.5, 0, 4));
  s::SyntheticNoise noise;
  noise.sigma_rel = sigma_rel;
  noise.seed = 3;
  return s::renderSyntheticFrame(smallCamera(), T, wall(), noise, id, id);
}

double rmsToWall(const s::SurfelMap& map) {
  double sum = 0.0;
  map.forEach([&sum](const s::Surfel& sf) { sum += sf.p_W.y() * sf.p_W.y(); });
  return std::sqrt(sum / std::max<std::size_t>(1, map.size()));
}

}  // namespace

TEST(SurfelConfig, DefaultsAreValidAndBadValuesNamed) {
  s::SurfelMap::Config cfg;
  std::string why;
  EXPECT_TRUE(cfg.isValid(&why)) << why;
  cfg.stride_px = 0;
  EXPECT_FALSE(cfg.isValid(&why));
  EXPECT_NE(why.find("stride_px"), std::string::npos);
  cfg = s::SurfelMap::Config();
  cfg.max_depth_m = cfg.min_depth_m;
  EXPECT_FALSE(cfg.isValid(&why));
  EXPECT_NE(why.find("max_depth_m"), std::string::npos);
  cfg = s::SurfelMap::Config();
  cfg.sigma_max_m = std::nan("");
  EXPECT_FALSE(cfg.isValid(&why));
  EXPECT_FALSE(cfg.isValid(nullptr));  // a null why is tolerated
  EXPECT_THROW(s::SurfelMap m(cfg), std::invalid_argument);
}

TEST(SurfelMap, PlaneFromSeveralViewsFusesIntoOneLayerOnThePlane) {
  s::SurfelMap::Config cfg;
  cfg.num_threads = 2;
  s::SurfelMap map(cfg);
  std::string why;
  const s::FuseStats first = map.fuse(wallView(0.0, 0, 0.005), &why);
  ASSERT_TRUE(first.accepted) << why;
  const std::size_t n_first = map.size();
  EXPECT_EQ(n_first, first.created);
  EXPECT_GT(n_first, 3000u);  // 80 x 60 cells, nearly all on the wall
  for (int i = 1; i < 5; ++i) {
    const s::FuseStats st = map.fuse(wallView(0.25 * i, i, 0.005), &why);
    ASSERT_TRUE(st.accepted) << why;
    EXPECT_GT(st.fused, 0.8 * st.measurements) << "view " << i;
  }
  // One layer: the views overlap mostly, so the count grows by the new parts only.
  EXPECT_LT(map.size(), 1.35 * n_first);
  // On the plane: the fused noise (0.5 % of 6-9 m, ~3-4 cm per view) averages down.
  const double rms = rmsToWall(map);
  EXPECT_LT(rms, 0.03);
  int bad_normals = 0, multi = 0;
  map.forEach([&](const s::Surfel& sf) {
    EXPECT_NEAR(sf.n_W.norm(), 1.0, 1e-4);
    // Per-view normals from 2 px depth differences with 3-4 cm noise are ~10 deg off.
    bad_normals += sf.n_W.dot(Eigen::Vector3f(0, -1, 0)) < std::cos(20.0 * M_PI / 180.0);
    multi += sf.fused_count >= 3;
    EXPECT_GT(sf.radius_m, 0.f);
  });
  EXPECT_LT(bad_normals, 0.03 * map.size());
  EXPECT_GT(multi, 0.5 * map.size());
}

TEST(SurfelMap, NoiseFreePlaneIsExact) {
  s::SurfelMap map;
  std::string why;
  ASSERT_TRUE(map.fuse(wallView(0.0, 0), &why).accepted) << why;
  ASSERT_TRUE(map.fuse(wallView(0.5, 1), &why).accepted) << why;
  EXPECT_LT(rmsToWall(map), 1e-4);
  map.forEach([](const s::Surfel& sf) {
    EXPECT_GT(sf.n_W.dot(Eigen::Vector3f(0, -1, 0)), 0.999f);
    // ElasticFusion radius: stride * sqrt(2) * d / f / cos(angle); d <= ~10 m here, f = 80.
    EXPECT_LT(sf.radius_m, 2 * std::sqrt(2.0) * 12.0 / 80.0 / std::cos(M_PI / 3));
  });
}

TEST(SurfelMap, WeightsFollowThePaper) {
  EXPECT_NEAR(s::SurfelMap::pixelWeight(s::kFlagConverged, 0.01f, 1.0, 0.04), 0.9, 1e-6);
  EXPECT_NEAR(s::SurfelMap::pixelWeight(s::kFlagInterpolated, 0.01f, 1.0, 0.04), 0.8, 1e-6);
  EXPECT_NEAR(s::SurfelMap::pixelWeight(s::kFlagInterpolated, NAN, 1.0, 0.09), 0.7, 1e-6);
  EXPECT_TRUE(std::isnan(s::SurfelMap::pixelWeight(s::kFlagConverged, -0.01f, 1.0, 0.04)));
  EXPECT_TRUE(std::isnan(s::SurfelMap::pixelWeight(s::kFlagConverged, NAN, 1.0, 0.04)));
  EXPECT_LE(s::SurfelMap::pixelWeight(s::kFlagConverged, 1.44f, 1.0, 0.04), 0.0);

  // Left half converged (variance 0.01 m^2: w = 0.9), right half interpolated (w = 0.8),
  // bottom rows converged with variance 1.44 m^2 (w = -0.2: no surfel).
  s::DepthFrame f = wallView(0.0, 0);
  for (int y = 0; y < f.flags.rows; ++y) {
    for (int x = 0; x < f.flags.cols; ++x) {
      const bool left = x < f.flags.cols / 2;
      f.flags.at<std::uint8_t>(y, x) = left ? s::kFlagConverged : s::kFlagInterpolated;
      f.variance_m2.at<float>(y, x) = y >= 100 && left ? 1.44f : 0.01f;
    }
  }
  s::SurfelMap::Config cfg;
  cfg.theta_var_m2 = 0.04;
  s::SurfelMap map(cfg);
  std::string why;
  const s::FuseStats st = map.fuse(f, &why);
  ASSERT_TRUE(st.accepted) << why;
  EXPECT_GT(st.skipped_weight, 0u);
  int w09 = 0, w08 = 0;
  const c::Transform T_C_W = f.T_W_C.inverse();
  map.forEach([&](const s::Surfel& sf) {
    const Eigen::Vector2d uv = f.camera.project(T_C_W * sf.p_W.cast<double>());
    if (uv.x() < 78) {
      EXPECT_NEAR(sf.weight, 0.9f, 1e-5);
      EXPECT_LT(uv.y(), 100.5);
      ++w09;
    } else if (uv.x() > 82) {
      EXPECT_NEAR(sf.weight, 0.8f, 1e-5);
      ++w08;
    }
  });
  EXPECT_GT(w09, 1000);
  EXPECT_GT(w08, 1000);
}

TEST(SurfelMap, SecondViewOfTheSameSurfaceIncreasesWeights) {
  s::SurfelMap map;
  std::string why;
  ASSERT_TRUE(map.fuse(wallView(0.0, 0), &why).accepted);
  const std::size_t n = map.size();
  const s::FuseStats st = map.fuse(wallView(0.05, 1), &why);
  ASSERT_TRUE(st.accepted);
  EXPECT_LT(st.created, 0.05 * n);
  EXPECT_LT(map.size(), 1.05 * n);
  double mean_w = 0.0;
  map.forEach([&mean_w](const s::Surfel& sf) { mean_w += sf.weight; });
  mean_w /= map.size();
  EXPECT_GT(mean_w, 1.8);  // 1.0 per view (variance 0), most fused twice
  // The weight cap holds.
  s::SurfelMap::Config cfg;
  cfg.max_weight = 2.5;
  s::SurfelMap capped(cfg);
  for (int i = 0; i < 5; ++i) ASSERT_TRUE(capped.fuse(wallView(0.0, i), &why).accepted);
  capped.forEach([](const s::Surfel& sf) { EXPECT_LE(sf.weight, 2.5f); });
}

TEST(SurfelMap, InactiveLowWeightSurfelsAreRemoved) {
  s::SurfelMap::Config cfg;
  cfg.inactive_frames = 2;
  cfg.min_weight = 1.5;
  s::SurfelMap map(cfg);
  std::string why;
  // Left part seen twice (weight 2), the right part of the second view once (weight 1).
  ASSERT_TRUE(map.fuse(wallView(0.0, 0), &why).accepted);
  ASSERT_TRUE(map.fuse(wallView(3.0, 1), &why).accepted);
  const std::size_t n = map.size();
  std::size_t heavy = 0;
  map.forEach([&heavy](const s::Surfel& sf) { heavy += sf.weight >= 1.5f; });
  ASSERT_GT(heavy, 1000u);
  ASSERT_GT(n - heavy, 500u);
  // Elsewhere: a wall far away on the other side (x = 100).
  s::SyntheticRect far;
  far.origin_W = Eigen::Vector3d(90, 20, 0);
  far.axis_u_W = Eigen::Vector3d(20, 0, 0);
  far.axis_v_W = Eigen::Vector3d(0, 0, 8);
  const c::Transform T = s::lookAt(Eigen::Vector3d(100, 14, 4), Eigen::Vector3d(100, 20, 4));
  std::size_t removed = 0;
  for (int i = 0; i < 3; ++i) {
    const s::FuseStats st = map.fuse(
        s::renderSyntheticFrame(smallCamera(), T, {far}, s::SyntheticNoise(), 10 + i, 10 + i),
        &why);
    ASSERT_TRUE(st.accepted) << why;
    removed += st.removed;
    if (i < 1) {
      EXPECT_EQ(st.removed, 0u) << "frame " << i;
    }
  }
  // After frame 4 (index 4), surfels last fused at 0 or 1 are more than 2 frames old.
  EXPECT_EQ(removed, n - heavy);
  std::size_t old_left = 0;
  map.forEach([&](const s::Surfel& sf) {
    if (sf.p_W.y() < 1.0f) {
      ++old_left;
      EXPECT_GE(sf.weight, 1.5f);
      EXPECT_TRUE(map.isInactive(sf));
    } else {
      EXPECT_FALSE(map.isInactive(sf));
    }
  });
  EXPECT_EQ(old_left, heavy);
}

TEST(SurfelMap, PoseUpdateMovesSurfelsWithTheirKeyframe) {
  s::SurfelMap map;
  std::string why;
  ASSERT_TRUE(map.fuse(wallView(0.0, 7), &why).accepted);
  // Another keyframe sees a far wall: its surfels must not move.
  s::SyntheticRect far;
  far.origin_W = Eigen::Vector3d(90, 20, 0);
  far.axis_u_W = Eigen::Vector3d(20, 0, 0);
  far.axis_v_W = Eigen::Vector3d(0, 0, 8);
  const c::Transform T_far = s::lookAt(Eigen::Vector3d(100, 14, 4), Eigen::Vector3d(100, 20, 4));
  ASSERT_TRUE(
      map.fuse(s::renderSyntheticFrame(smallCamera(), T_far, {far}, s::SyntheticNoise(), 9, 9),
               &why)
          .accepted);
  const std::vector<s::Surfel> before = map.surfels();
  c::Transform T_old;
  ASSERT_TRUE(map.keyframePose(7, &T_old));
  c::Transform delta = c::Transform::Identity();
  delta.linear() = c::expSO3(Eigen::Vector3d(0.02, -0.05, 0.1));
  delta.translation() = Eigen::Vector3d(0.3, -0.2, 0.1);
  const c::Transform T_new = delta * T_old;
  c::Transform nan_pose = T_new;
  nan_pose.translation().x() = NAN;
  // Unknown id 55 and a NaN pose for 9 are ignored.
  const std::size_t moved = map.updatePoses({7, 55, 9}, {T_new, T_new, nan_pose});
  const std::vector<s::Surfel> after = map.surfels();
  ASSERT_EQ(before.size(), after.size());
  std::size_t n7 = 0;
  for (std::size_t i = 0; i < before.size(); ++i) {
    if (before[i].anchor_keyframe == 7) {
      ++n7;
      const Eigen::Vector3d expect = delta * before[i].p_W.cast<double>();
      EXPECT_LT((after[i].p_W.cast<double>() - expect).norm(), 1e-4);
      const Eigen::Vector3d n_expect = delta.linear() * before[i].n_W.cast<double>();
      EXPECT_LT((after[i].n_W.cast<double>() - n_expect).norm(), 1e-4);
    } else {
      EXPECT_EQ(before[i].anchor_keyframe, 9u);
      EXPECT_EQ(after[i].p_W, before[i].p_W);
    }
  }
  EXPECT_EQ(moved, n7);
  EXPECT_GT(n7, 1000u);
  c::Transform T_now;
  ASSERT_TRUE(map.keyframePose(7, &T_now));
  EXPECT_TRUE(T_now.isApprox(T_new));
  // The same update again moves nothing.
  EXPECT_EQ(map.updatePoses({7}, {T_new}), 0u);
  // The deformed map agrees with the corrected pose: the same depth map, now at T_new,
  // fuses into the moved surfels instead of creating new ones.
  s::DepthFrame again = wallView(0.0, 8);
  again.T_W_C = T_new;
  const s::FuseStats st = map.fuse(again, &why);
  ASSERT_TRUE(st.accepted) << why;
  EXPECT_GT(st.fused, 0.9 * st.measurements);
  EXPECT_LT(st.created, 0.02 * st.measurements);
}

TEST(SurfelMap, BadFramesAreRejectedAndBadPixelsSkipped) {
  s::SurfelMap map;
  std::string why;
  const s::DepthFrame good = wallView(0.0, 0);

  s::DepthFrame f = good;
  f.variance_m2 = cv::Mat(60, 80, CV_32F, cv::Scalar(0.f));
  s::FuseStats st = map.fuse(f, &why);
  EXPECT_FALSE(st.accepted);
  EXPECT_NE(why.find("variance"), std::string::npos) << why;

  f = good;
  f.depth_m = cv::Mat();
  EXPECT_FALSE(map.fuse(f, &why).accepted);
  EXPECT_NE(why.find("depth is empty"), std::string::npos) << why;

  f = good;
  good.depth_m.convertTo(f.depth_m, CV_64F);
  EXPECT_FALSE(map.fuse(f, &why).accepted);
  EXPECT_NE(why.find("wrong type"), std::string::npos) << why;

  f = good;
  f.flags = cv::Mat(good.depth_m.size(), CV_8UC3, cv::Scalar(1, 1, 1));
  EXPECT_FALSE(map.fuse(f, &why).accepted);

  f = good;
  f.image = cv::Mat(10, 10, CV_8U, cv::Scalar(0));
  EXPECT_FALSE(map.fuse(f, &why).accepted);
  EXPECT_NE(why.find("image"), std::string::npos) << why;

  f = good;
  f.T_W_C.translation().x() = NAN;
  EXPECT_FALSE(map.fuse(f, &why).accepted);
  EXPECT_NE(why.find("pose"), std::string::npos) << why;

  f = good;
  f.camera = c::PinholeCamera();
  EXPECT_FALSE(map.fuse(f, &why).accepted);
  EXPECT_EQ(map.size(), 0u);
  EXPECT_EQ(map.frames(), 0u);

  // Bad pixels: inf depth, negative depth, negative / NaN variance on converged pixels.
  f = good;
  f.depth_m = good.depth_m.clone();
  f.variance_m2 = good.variance_m2.clone();
  for (int x = 0; x < 160; ++x) {
    f.depth_m.at<float>(11, x) = std::numeric_limits<float>::infinity();
    f.depth_m.at<float>(31, x) = -3.f;
    f.variance_m2.at<float>(51, x) = -1.f;
    f.variance_m2.at<float>(71, x) = NAN;
  }
  f.depth_m.at<float>(91, 41) = NAN;
  st = map.fuse(f, &why);
  ASSERT_TRUE(st.accepted) << why;
  EXPECT_EQ(st.skipped_range, 160u);
  EXPECT_EQ(st.skipped_variance, 160u);
  map.forEach([](const s::Surfel& sf) {
    EXPECT_TRUE(sf.p_W.allFinite());
    EXPECT_TRUE(sf.n_W.allFinite());
    EXPECT_TRUE(std::isfinite(sf.weight));
  });
}

namespace {

// A view from 6 m of a wall of width_m in the plane y = 20, centred on x = x_m, seen once:
// every surfel it creates weighs 1 (no noise: variance 0, so sigma_max - 0).
s::DepthFrame stripView(double x_m, double width_m, std::uint32_t id) {
  s::SyntheticRect r;
  r.origin_W = Eigen::Vector3d(x_m - 0.5 * width_m, 20, 0);
  r.axis_u_W = Eigen::Vector3d(width_m, 0, 0);
  r.axis_v_W = Eigen::Vector3d(0, 0, 8);
  const c::Transform T = s::lookAt(Eigen::Vector3d(x_m, 14, 4), Eigen::Vector3d(x_m, 20, 4));
  return s::renderSyntheticFrame(smallCamera(), T, {r}, s::SyntheticNoise(), id, id);
}

struct WeightCount {
  std::size_t light = 0, heavy = 0;  // weight 1 / weight 2
};

WeightCount countByWeight(const s::SurfelMap& map) {
  WeightCount n;
  map.forEach([&n](const s::Surfel& sf) {
    if (std::abs(sf.weight - 1.f) < 1e-4f) ++n.light;
    if (std::abs(sf.weight - 2.f) < 1e-4f) ++n.heavy;
  });
  return n;
}

// Light strip A, the wall twice (heavy), light strip C: the light surfels are both older
// and newer than the heavy ones, and lie on both sides of them in storage, so only "lightest
// first" evicts light surfels alone.
const std::vector<s::DepthFrame>& evictionHistory() {
  static const std::vector<s::DepthFrame> frames = {stripView(100, 4, 0), wallView(0.0, 1),
                                                    wallView(0.0, 2), stripView(200, 4, 3)};
  return frames;
}

}  // namespace

TEST(SurfelMap, MemoryCapEvictsInactiveLightSurfelsFirst) {
  s::SurfelMap::Config cfg;
  cfg.inactive_frames = 0;
  cfg.min_weight = 0.0;  // nothing removed by the weight rule
  std::string why;
  // Without a cap: the counts of each class and of the frame that will need room.
  s::SurfelMap probe(cfg);
  std::vector<std::size_t> created;
  for (const s::DepthFrame& f : evictionHistory()) {
    const s::FuseStats st = probe.fuse(f, &why);
    ASSERT_TRUE(st.accepted) << why;
    created.push_back(st.created);
  }
  const WeightCount before = countByWeight(probe);
  ASSERT_EQ(before.light + before.heavy, probe.size());  // two weight classes, nothing else
  ASSERT_EQ(before.light, created[0] + created[3]);
  ASSERT_EQ(before.heavy, created[1]);
  const s::DepthFrame big = stripView(300, 20, 4);  // fills the image: the most new surfels
  const std::size_t n_big = s::SurfelMap(cfg).fuse(big, &why).created;
  // Room for the big frame costs more surfels than either light strip holds, fewer than both.
  const std::size_t needed = created[0] + created[3] / 2;
  ASSERT_GT(needed, std::max(created[0], created[3]));
  ASSERT_GT(n_big, needed);  // the history itself fits under the cap

  cfg.max_surfels = probe.size() + n_big - needed;
  s::SurfelMap map(cfg);
  for (const s::DepthFrame& f : evictionHistory()) {
    const s::FuseStats st = map.fuse(f, &why);
    ASSERT_TRUE(st.accepted) << why;
    ASSERT_EQ(st.evicted, 0u);
  }
  const s::FuseStats st = map.fuse(big, &why);
  ASSERT_TRUE(st.accepted) << why;
  EXPECT_EQ(st.evicted, needed);
  EXPECT_EQ(st.created, n_big);
  EXPECT_EQ(st.dropped_cap, 0u);
  EXPECT_EQ(map.size(), cfg.max_surfels);
  const WeightCount after = countByWeight(map);
  EXPECT_EQ(after.heavy, before.heavy);  // every heavy surfel survives
  EXPECT_EQ(after.light, before.light - needed + n_big);
  std::size_t wall_left = 0;
  map.forEach([&wall_left](const s::Surfel& sf) { wall_left += sf.p_W.y() < 1.f; });
  EXPECT_EQ(wall_left, before.heavy);
}

TEST(SurfelMap, MemoryCapDropsNewSurfelsWhenTooFewAreInactive) {
  s::SurfelMap::Config cfg;
  cfg.inactive_frames = 0;
  cfg.min_weight = 0.0;
  cfg.max_surfels = 2500;
  s::SurfelMap map(cfg);
  std::string why;
  const s::FuseStats first = map.fuse(stripView(100, 4, 0), &why);
  ASSERT_TRUE(first.accepted) << why;
  ASSERT_LT(first.created, cfg.max_surfels);
  EXPECT_EQ(first.dropped_cap, 0u);
  // A full view: more new surfels than the cap, so even evicting every inactive one leaves
  // some of them out.
  const s::FuseStats st = map.fuse(stripView(300, 20, 1), &why);
  ASSERT_TRUE(st.accepted) << why;
  ASSERT_EQ(st.fused, 0u);
  ASSERT_GT(st.measurements, cfg.max_surfels);
  EXPECT_EQ(st.evicted, first.created);
  EXPECT_EQ(st.created, cfg.max_surfels);
  EXPECT_EQ(st.dropped_cap, st.measurements - cfg.max_surfels);
  EXPECT_EQ(map.size(), cfg.max_surfels);
  // The next view of the same strip: everything fuses (the surfels are active now, none can
  // be evicted), and the part of it that had no room is dropped again.
  const s::FuseStats again = map.fuse(stripView(300, 20, 2), &why);
  ASSERT_TRUE(again.accepted) << why;
  EXPECT_EQ(again.evicted, 0u);
  EXPECT_EQ(again.created, 0u);
  EXPECT_GT(again.dropped_cap, 0u);
  EXPECT_EQ(again.fused + again.dropped_cap, again.measurements);
  EXPECT_EQ(map.size(), cfg.max_surfels);
}

TEST(SurfelMap, RevisitAfterCullingAndCompactionFusesIntoTheOldSurfels) {
  s::SurfelMap::Config cfg;
  cfg.inactive_frames = 2;
  cfg.min_weight = 1.5;
  s::SurfelMap map(cfg);
  std::string why;
  ASSERT_TRUE(map.fuse(wallView(0.0, 0), &why).accepted);
  ASSERT_TRUE(map.fuse(wallView(0.0, 1), &why).accepted);  // weight 2: kept when inactive
  const std::size_t n_wall = map.size();
  // Far walls seen once each (light, removed later): the wall is out of view (culled) and
  // the dead slots get compacted away.
  bool compacted = false;
  for (int i = 0; i < 12; ++i) {
    s::SyntheticRect far;
    far.origin_W = Eigen::Vector3d(90 + 30 * i, 20, 0);
    far.axis_u_W = Eigen::Vector3d(20, 0, 0);
    far.axis_v_W = Eigen::Vector3d(0, 0, 8);
    const Eigen::Vector3d c_W(100 + 30 * i, 14, 4);
    const s::FuseStats st = map.fuse(
        s::renderSyntheticFrame(smallCamera(), s::lookAt(c_W, c_W + Eigen::Vector3d(0, 6, 0)),
                                {far}, s::SyntheticNoise(), 10 + i, 10 + i),
        &why);
    ASSERT_TRUE(st.accepted) << why;
    EXPECT_EQ(st.fused, 0u);
    compacted |= st.compacted;
  }
  EXPECT_TRUE(compacted);
  std::size_t wall_left = 0;
  map.forEach([&wall_left](const s::Surfel& sf) { wall_left += sf.p_W.y() < 1.f; });
  EXPECT_EQ(wall_left, n_wall);
  // Back at the wall: it fuses into the old surfels.
  const s::FuseStats st = map.fuse(wallView(0.0, 30), &why);
  ASSERT_TRUE(st.accepted);
  EXPECT_GT(st.fused, 0.95 * st.measurements);
  EXPECT_EQ(st.created, 0u);
  map.forEach([](const s::Surfel& sf) {
    if (sf.p_W.y() < 1.f) {
      EXPECT_EQ(sf.last_fused_keyframe, 30u);
    }
  });
}

TEST(SurfelMap, CheckpointRestoresEverySurfelFieldAndTheAnchors) {
  s::SurfelMap map;
  std::string why;
  for (std::uint32_t i = 0; i < 3; ++i)
    ASSERT_TRUE(map.fuse(wallView(0.5 * i, 10 + i, 0.002), &why).accepted) << why;
  const std::string path = ::testing::TempDir() + "/surfels.ckpt";
  ASSERT_TRUE(map.writeCheckpoint(path, &why)) << why;
  s::SurfelMap restored;
  ASSERT_TRUE(restored.fuse(wallView(3.0, 99), &why).accepted);  // replaced by the checkpoint
  ASSERT_TRUE(restored.readCheckpoint(path, &why)) << why;
  EXPECT_EQ(restored.frames(), map.frames());
  const std::vector<s::Surfel> a = map.surfels(), b = restored.surfels();
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].p_W, b[i].p_W);
    EXPECT_EQ(a[i].n_W, b[i].n_W);
    EXPECT_EQ(a[i].rgb, b[i].rgb);
    EXPECT_EQ(a[i].weight, b[i].weight);
    EXPECT_EQ(a[i].radius_m, b[i].radius_m);
    EXPECT_EQ(a[i].anchor_keyframe, b[i].anchor_keyframe);
    EXPECT_EQ(a[i].fused_count, b[i].fused_count);
    EXPECT_EQ(a[i].last_fused_frame, b[i].last_fused_frame);
    EXPECT_EQ(a[i].last_fused_stamp_s, b[i].last_fused_stamp_s);
  }
  c::Transform T_a, T_b;
  ASSERT_TRUE(map.keyframePose(11, &T_a));
  ASSERT_TRUE(restored.keyframePose(11, &T_b));
  EXPECT_TRUE(T_a.matrix().isApprox(T_b.matrix()));
  EXPECT_FALSE(restored.keyframePose(99, &T_b));
  // The anchors hold: a pose update of keyframe 12 moves the same surfels in both.
  c::Transform T_new = T_a;
  ASSERT_TRUE(map.keyframePose(12, &T_new));
  T_new.translation() += Eigen::Vector3d(0.2, 0.0, 0.0);
  EXPECT_EQ(map.updatePoses({12}, {T_new}), restored.updatePoses({12}, {T_new}));
  // The same next depth map fuses the same way into both.
  const s::FuseStats sa = map.fuse(wallView(1.7, 20, 0.002), &why);
  const s::FuseStats sb = restored.fuse(wallView(1.7, 20, 0.002), &why);
  EXPECT_EQ(sa.fused, sb.fused);
  EXPECT_EQ(sa.created, sb.created);
  EXPECT_EQ(map.size(), restored.size());
}

TEST(SurfelMap, BadCheckpointsAreNamedAndLeaveTheMapUnchanged) {
  s::SurfelMap map;
  std::string why;
  ASSERT_TRUE(map.fuse(wallView(0.0, 1), &why).accepted);
  const std::size_t n = map.size();
  const std::string dir = ::testing::TempDir();
  EXPECT_FALSE(map.readCheckpoint(dir + "/no_such.ckpt", &why));
  EXPECT_NE(why.find("cannot open"), std::string::npos) << why;
  {
    std::ofstream f(dir + "/foreign.ckpt", std::ios::binary);
    f << "ply\nformat ascii 1.0\n";
  }
  EXPECT_FALSE(map.readCheckpoint(dir + "/foreign.ckpt", &why));
  EXPECT_NE(why.find("not a surfel checkpoint"), std::string::npos) << why;
  ASSERT_TRUE(map.writeCheckpoint(dir + "/whole.ckpt", &why));
  std::ifstream in(dir + "/whole.ckpt", std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  {
    std::ofstream f(dir + "/cut.ckpt", std::ios::binary);
    f.write(bytes.data(), static_cast<std::streamsize>(bytes.size() - 10));
  }
  EXPECT_FALSE(map.readCheckpoint(dir + "/cut.ckpt", &why));
  EXPECT_NE(why.find("truncated in surfel"), std::string::npos) << why;
  EXPECT_EQ(map.size(), n);
  EXPECT_FALSE(map.writeCheckpoint("/no/such/dir/x.ckpt", &why));
}
