#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "active_mvs/slam/bundle_adjustment.h"
#include "active_mvs/slam/reprojection_error.h"

namespace s = active_mvs::slam;
namespace c = active_mvs::common;

namespace {

const c::PinholeCamera kCamera = c::PinholeCamera::fromHorizontalFov(752, 480, M_PI / 2.0);
constexpr double kBaseline = 0.11;

/// Auto-diff Jacobians of `cost` at the parameters against central differences.
void expectJacobiansMatch(ceres::CostFunction* autodiff, ceres::CostFunction* numeric,
                          std::vector<double*> params) {
  const int nr = autodiff->num_residuals();
  ASSERT_EQ(nr, numeric->num_residuals());
  const std::vector<int32_t>& sizes = autodiff->parameter_block_sizes();
  std::vector<std::vector<double>> ja(sizes.size()), jn(sizes.size());
  std::vector<double*> pa, pn;
  for (std::size_t b = 0; b < sizes.size(); ++b) {
    ja[b].resize(nr * sizes[b]);
    jn[b].resize(nr * sizes[b]);
    pa.push_back(ja[b].data());
    pn.push_back(jn[b].data());
  }
  std::vector<double> ra(nr), rn(nr);
  ASSERT_TRUE(autodiff->Evaluate(params.data(), ra.data(), pa.data()));
  ASSERT_TRUE(numeric->Evaluate(params.data(), rn.data(), pn.data()));
  for (int r = 0; r < nr; ++r) EXPECT_NEAR(ra[r], rn[r], 1e-9);
  for (std::size_t b = 0; b < sizes.size(); ++b)
    for (std::size_t k = 0; k < ja[b].size(); ++k)
      EXPECT_NEAR(ja[b][k], jn[b][k], 1e-5 * (1.0 + std::abs(ja[b][k])))
          << "block " << b << " entry " << k;
  delete autodiff;
  delete numeric;
}

}  // namespace

TEST(ReprojectionError, AutoDiffJacobiansMatchCentralDifferences) {
  const s::Intrinsics k{kCamera.fx(), kCamera.fy(), kCamera.cx(), kCamera.cy(), kBaseline};
  Eigen::Quaterniond q(c::expSO3(Eigen::Vector3d(0.2, -0.1, 0.3)));
  Eigen::Vector3d t(0.3, -0.5, 1.2), p(1.0, 0.5, 6.0);
  for (double ur : {-1.0, 300.0}) {
    auto* ad = s::ReprojectionError::create(k, 400, 250, ur, 1.2);
    ceres::CostFunction* nd =
        ur >= 0.0
            ? static_cast<ceres::CostFunction*>(
                  new ceres::NumericDiffCostFunction<s::ReprojectionError, ceres::CENTRAL, 3, 4, 3,
                                                     3>(
                      new s::ReprojectionError(k, 400, 250, ur, 1.2)))
            : new ceres::NumericDiffCostFunction<s::ReprojectionError, ceres::CENTRAL, 2, 4, 3, 3>(
                  new s::ReprojectionError(k, 400, 250, ur, 1.2));
    expectJacobiansMatch(ad, nd, {q.coeffs().data(), t.data(), p.data()});
  }
}

TEST(RelativePoseError, AutoDiffJacobiansMatchCentralDifferences) {
  Eigen::Quaterniond qi(c::expSO3(Eigen::Vector3d(0.2, -0.1, 0.3)));
  Eigen::Quaterniond qj(c::expSO3(Eigen::Vector3d(0.25, -0.05, 0.4)));
  Eigen::Vector3d ti(1, 2, 3), tj(1.5, 2.2, 2.9);
  const Eigen::Quaterniond qm(c::expSO3(Eigen::Vector3d(0.05, 0.02, 0.1)));
  const Eigen::Vector3d tm(0.4, 0.3, -0.2);
  expectJacobiansMatch(
      s::RelativePoseError::create(qm, tm, 10.0, 100.0),
      new ceres::NumericDiffCostFunction<s::RelativePoseError, ceres::CENTRAL, 6, 4, 3, 4, 3>(
          new s::RelativePoseError(qm, tm, 10.0, 100.0)),
      {qi.coeffs().data(), ti.data(), qj.coeffs().data(), tj.data()});
}

TEST(BundleAdjustment, ConvergesFromPerturbedPosesAndPoints) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  std::normal_distribution<double> N(0.0, 1.0);
  // Six cameras along x looking along +y (optical z = world y), 400 points 5-15 m ahead.
  std::vector<c::Transform> T_W_C(6);
  for (int i = 0; i < 6; ++i) {
    T_W_C[i] = c::Transform::Identity();
    T_W_C[i].linear() << 1, 0, 0, 0, 0, 1, 0, -1, 0;
    T_W_C[i].translation() = Eigen::Vector3d(0.5 * i, 0, 0);
  }
  std::vector<Eigen::Vector3d> p_W;
  for (int j = 0; j < 400; ++j) p_W.emplace_back(1.25 + 6 * U(rng), 10 + 5 * U(rng), 3 * U(rng));
  s::BundleProblem pb;
  for (int i = 0; i < 6; ++i) pb.cameras.push_back({T_W_C[i].inverse(), i == 0});
  for (int j = 0; j < 400; ++j) {
    pb.points_W.push_back(p_W[j] + 0.05 * Eigen::Vector3d(N(rng), N(rng), N(rng)));
    for (int i = 0; i < 6; ++i) {
      const Eigen::Vector3d p_C = T_W_C[i].inverse() * p_W[j];
      Eigen::Vector2d uv;
      if (!kCamera.projectToImage(p_C, &uv)) continue;
      s::BundleProblem::Observation o;
      o.camera = i;
      o.point = j;
      o.uv = uv + 0.3 * Eigen::Vector2d(N(rng), N(rng));
      if (j % 2 == 0) o.u_right = o.uv.x() - kCamera.fx() * kBaseline / p_C.z() + 0.3 * N(rng);
      if (j % 50 == 7 && i == 3) o.uv += Eigen::Vector2d(30, -20);  // a few gross outliers
      pb.observations.push_back(o);
    }
  }
  for (int i = 1; i < 6; ++i) {
    c::Transform d = c::Transform::Identity();
    d.linear() = c::expSO3(0.01 * Eigen::Vector3d(N(rng), N(rng), N(rng)));
    d.translation() = 0.05 * Eigen::Vector3d(N(rng), N(rng), N(rng));
    pb.cameras[i].T_C_W = d * pb.cameras[i].T_C_W;
  }
  double before = 0.0;
  for (int i = 1; i < 6; ++i)
    before = std::max(
        before, (pb.cameras[i].T_C_W.inverse().translation() - T_W_C[i].translation()).norm());
  EXPECT_GT(before, 0.05);
  s::BundleConfig cfg;
  cfg.max_iterations = 30;
  cfg.max_time_s = 10.0;
  const s::BundleResult r = s::solveBundle(kCamera, kBaseline, cfg, &pb);
  ASSERT_TRUE(r.ok);
  EXPECT_LT(r.final_cost, 0.05 * r.initial_cost);
  for (int i = 0; i < 6; ++i) {
    const c::Transform T = pb.cameras[i].T_C_W.inverse();
    EXPECT_LT((T.translation() - T_W_C[i].translation()).norm(), 0.01) << "camera " << i;
    EXPECT_LT(c::rotationAngle(T.linear(), T_W_C[i].linear()), 0.001) << "camera " << i;
  }
  int flagged = 0, gross = 0;
  for (std::size_t k = 0; k < pb.observations.size(); ++k) {
    const bool is_gross = pb.observations[k].point % 50 == 7 && pb.observations[k].camera == 3;
    gross += is_gross;
    flagged += is_gross && r.outlier[k];
  }
  EXPECT_EQ(flagged, gross) << "every gross outlier flagged";
}
