#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "active_mvs/slam/pose_graph.h"

namespace s = active_mvs::slam;
namespace c = active_mvs::common;

TEST(PoseGraph, CorrectsASyntheticLoop) {
  // 60 poses on a circle of 10 m radius, camera looking at the centre.
  const int n = 60;
  std::vector<c::Transform> truth(n);
  for (int k = 0; k < n; ++k) {
    const double a = 2.0 * M_PI * k / n;
    truth[k] =
        c::lookAt(Eigen::Vector3d(10 * std::cos(a), 10 * std::sin(a), 3), Eigen::Vector3d(0, 0, 3));
  }
  // Odometry with a bias (1 mrad of yaw per step and 0.5 % of scale) and noise: the
  // integrated poses drift; the loop edge (last to first) is measured exactly.
  std::mt19937 rng(3);
  std::normal_distribution<double> N(0.0, 1.0);
  std::vector<s::PoseGraphEdge> edges;
  std::vector<c::Transform> est(n);
  est[0] = truth[0];
  for (int k = 0; k + 1 < n; ++k) {
    c::Transform m = truth[k].inverse() * truth[k + 1];
    m.translation() *= 1.005;
    m.translation() += 0.003 * Eigen::Vector3d(N(rng), N(rng), N(rng));
    m.linear() = m.linear() * c::expSO3(Eigen::Vector3d(0, 0.001, 0) +
                                        0.0003 * Eigen::Vector3d(N(rng), N(rng), N(rng)));
    edges.push_back({k, k + 1, m, 1.0, false});
    est[k + 1] = est[k] * m;
  }
  const double drift = (est[n - 1].translation() - truth[n - 1].translation()).norm();
  auto rmse = [&] {
    double sum_sq = 0.0;
    for (int k = 0; k < n; ++k)
      sum_sq += (est[k].translation() - truth[k].translation()).squaredNorm();
    return std::sqrt(sum_sq / n);
  };
  const double rmse_before = rmse();
  EXPECT_GT(drift, 0.5);  // 25 sigmas of an edge: a robust loss on the loop would ignore it
  edges.push_back({0, n - 1, truth[0].inverse() * truth[n - 1], 10.0, false});
  s::PoseGraphConfig cfg;
  const s::PoseGraphResult r = s::optimisePoseGraph(edges, {0}, cfg, &est);
  ASSERT_TRUE(r.ok);
  // The loop's error is spread over the odometry edges: the end meets the start, and the
  // trajectory as a whole is closer to the truth.
  EXPECT_LT((est[n - 1].translation() - truth[n - 1].translation()).norm(), 0.1 * drift);
  EXPECT_LT(rmse(), 0.5 * rmse_before) << "before " << rmse_before;
  EXPECT_TRUE(est[0].isApprox(truth[0])) << "node 0 held";
}

TEST(PoseGraph, NothingToOptimise) {
  std::vector<c::Transform> poses(3, c::Transform::Identity());
  EXPECT_FALSE(s::optimisePoseGraph({}, {0}, s::PoseGraphConfig(), &poses).ok);
}
