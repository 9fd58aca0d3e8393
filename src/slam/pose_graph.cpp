#include "active_mvs/slam/pose_graph.h"

#include <cmath>

#include "active_mvs/common/validation.h"
#include "active_mvs/slam/reprojection_error.h"

namespace active_mvs {
namespace slam {

bool PoseGraphConfig::isValid(std::string* why) const {
  if (!(translation_sigma_m > 0.0 && rotation_sigma_rad > 0.0))
    return common::invalid(why, "translation_sigma_m and rotation_sigma_rad must be > 0");
  if (!(cauchy_scale > 0.0)) return common::invalid(why, "cauchy_scale must be > 0");
  if (max_iterations < 1) return common::invalid(why, "max_iterations must be >= 1");
  if (!(max_time_s > 0.0)) return common::invalid(why, "max_time_s must be > 0");
  return true;
}

PoseGraphResult optimisePoseGraph(const std::vector<PoseGraphEdge>& edges,
                                  const std::vector<int>& fixed, const PoseGraphConfig& config,
                                  std::vector<common::Transform>* T_W_C) {
  PoseGraphResult result;
  const int n = static_cast<int>(T_W_C->size());
  if (n == 0 || edges.empty()) return result;
  std::vector<Eigen::Quaterniond> q(n);
  std::vector<Eigen::Vector3d> t(n);
  for (int k = 0; k < n; ++k) {
    q[k] = Eigen::Quaterniond((*T_W_C)[k].linear());
    t[k] = (*T_W_C)[k].translation();
  }
  ceres::Problem::Options po;
  po.manifold_ownership = ceres::TAKE_OWNERSHIP;
  po.loss_function_ownership = ceres::TAKE_OWNERSHIP;
  ceres::Problem p(po);
  std::vector<bool> used(n, false);
  for (const PoseGraphEdge& e : edges) {
    if (e.i < 0 || e.j < 0 || e.i >= n || e.j >= n || e.i == e.j) continue;
    const double w = std::sqrt(e.weight);
    p.AddResidualBlock(
        RelativePoseError::create(Eigen::Quaterniond(e.T_i_j.linear()), e.T_i_j.translation(),
                                  w / config.translation_sigma_m, w / config.rotation_sigma_rad),
        e.robust ? new ceres::CauchyLoss(config.cauchy_scale) : nullptr, q[e.i].coeffs().data(),
        t[e.i].data(), q[e.j].coeffs().data(), t[e.j].data());
    used[e.i] = used[e.j] = true;
  }
  if (p.NumResidualBlocks() == 0) return result;
  for (int k = 0; k < n; ++k)
    if (used[k]) p.SetManifold(q[k].coeffs().data(), new ceres::EigenQuaternionManifold);
  std::vector<int> hold = fixed.empty() ? std::vector<int>{0} : fixed;
  for (int k : hold) {
    if (k < 0 || k >= n || !used[k]) continue;
    p.SetParameterBlockConstant(q[k].coeffs().data());
    p.SetParameterBlockConstant(t[k].data());
  }
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
  so.max_num_iterations = config.max_iterations;
  so.max_solver_time_in_seconds = config.max_time_s;
  so.num_threads = 1;
  ceres::Solver::Summary s;
  ceres::Solve(so, &p, &s);
  result.initial_cost = s.initial_cost;
  result.final_cost = s.final_cost;
  result.iterations = static_cast<int>(s.iterations.size());
  if (s.termination_type == ceres::FAILURE) return result;
  for (int k = 0; k < n; ++k) {
    if (!used[k]) continue;
    (*T_W_C)[k].linear() = q[k].normalized().toRotationMatrix();
    (*T_W_C)[k].translation() = t[k];
  }
  result.ok = true;
  return result;
}

}  // namespace slam
}  // namespace active_mvs
