#include "active_mvs/slam/bundle_adjustment.h"

#include <cmath>

#include "active_mvs/common/validation.h"
#include "active_mvs/slam/reprojection_error.h"

namespace active_mvs {
namespace slam {

bool BundleConfig::isValid(std::string* why) const {
  if (!(huber_px > 0.0)) return common::invalid(why, "huber_px must be > 0");
  if (max_iterations < 1) return common::invalid(why, "max_iterations must be >= 1");
  if (!(max_time_s > 0.0)) return common::invalid(why, "max_time_s must be > 0");
  if (!(outlier_chi2_mono > 0.0 && outlier_chi2_stereo > 0.0))
    return common::invalid(why, "outlier_chi2_mono and outlier_chi2_stereo must be > 0");
  return true;
}

namespace {

double squaredError(const common::PinholeCamera& cam, double b, const common::Transform& T_C_W,
                    const Eigen::Vector3d& p_W, const BundleProblem::Observation& o) {
  const Eigen::Vector3d p_C = T_C_W * p_W;
  if (p_C.z() <= 1e-3) return 1e9;
  const Eigen::Vector2d uv = cam.project(p_C);
  double e = (uv - o.uv).squaredNorm();
  if (o.u_right >= 0.0) e += std::pow(uv.x() - cam.fx() * b / p_C.z() - o.u_right, 2);
  return e / (o.sigma_px * o.sigma_px);
}

}  // namespace

BundleResult solveBundle(const common::PinholeCamera& camera, double baseline_m,
                         const BundleConfig& config, BundleProblem* problem) {
  BundleResult result;
  const std::size_t nc = problem->cameras.size(), no = problem->observations.size();
  result.outlier.assign(no, false);
  if (nc == 0 || no == 0) return result;
  const Intrinsics k{camera.fx(), camera.fy(), camera.cx(), camera.cy(), baseline_m};
  std::vector<Eigen::Quaterniond> q(nc);
  std::vector<Eigen::Vector3d> t(nc);
  bool any_fixed = false;
  for (std::size_t c = 0; c < nc; ++c) {
    q[c] = Eigen::Quaterniond(problem->cameras[c].T_C_W.linear());
    t[c] = problem->cameras[c].T_C_W.translation();
    any_fixed = any_fixed || problem->cameras[c].fixed;
  }
  for (int round = 0; round < 2; ++round) {
    ceres::Problem::Options po;
    po.manifold_ownership = ceres::TAKE_OWNERSHIP;
    ceres::Problem p(po);
    std::vector<bool> used(nc, false);
    for (std::size_t i = 0; i < no; ++i) {
      if (result.outlier[i]) continue;
      const BundleProblem::Observation& o = problem->observations[i];
      p.AddResidualBlock(ReprojectionError::create(k, o.uv.x(), o.uv.y(), o.u_right, o.sigma_px),
                         new ceres::HuberLoss(config.huber_px), q[o.camera].coeffs().data(),
                         t[o.camera].data(), problem->points_W[o.point].data());
      used[o.camera] = true;
    }
    bool held = false;
    for (std::size_t c = 0; c < nc; ++c) {
      if (!used[c]) continue;
      p.SetManifold(q[c].coeffs().data(), new ceres::EigenQuaternionManifold);
      if (problem->cameras[c].fixed || (!any_fixed && !held)) {
        p.SetParameterBlockConstant(q[c].coeffs().data());
        p.SetParameterBlockConstant(t[c].data());
        held = true;
      }
    }
    if (p.NumResidualBlocks() == 0) return result;
    ceres::Solver::Options so;
    so.linear_solver_type = ceres::SPARSE_SCHUR;
    so.max_num_iterations = config.max_iterations;
    so.max_solver_time_in_seconds = config.max_time_s;
    so.num_threads = 1;
    ceres::Solver::Summary s;
    ceres::Solve(so, &p, &s);
    if (round == 0) result.initial_cost = s.initial_cost;
    result.final_cost = s.final_cost;
    result.iterations += static_cast<int>(s.iterations.size());
    if (s.termination_type == ceres::FAILURE) return result;
    for (std::size_t c = 0; c < nc; ++c) {
      problem->cameras[c].T_C_W.linear() = q[c].normalized().toRotationMatrix();
      problem->cameras[c].T_C_W.translation() = t[c];
    }
    // Drop the observations that are still far off (they bend the rest under the loss).
    for (std::size_t i = 0; i < no; ++i) {
      const BundleProblem::Observation& o = problem->observations[i];
      const double e = squaredError(camera, baseline_m, problem->cameras[o.camera].T_C_W,
                                    problem->points_W[o.point], o);
      result.outlier[i] =
          e > (o.u_right >= 0.0 ? config.outlier_chi2_stereo : config.outlier_chi2_mono);
    }
  }
  result.ok = true;
  return result;
}

}  // namespace slam
}  // namespace active_mvs
