#include "active_mvs/common/mvs_heuristics.h"

#include <algorithm>
#include <cmath>

#include "active_mvs/common/validation.h"

namespace active_mvs {
namespace common {

bool MvsHeuristics::Config::isValid(std::string* why) const {
  if (!std::isfinite(alpha0_rad) || alpha0_rad <= 0.0 || alpha0_rad >= M_PI)
    return common::invalid(why, "alpha0_rad must be in (0, pi)");
  if (!std::isfinite(sigma_prx_rad) || sigma_prx_rad <= 0.0)
    return common::invalid(why, "sigma_prx_rad must be > 0");
  if (!std::isfinite(sigma_foc_rad) || sigma_foc_rad <= 0.0)
    return common::invalid(why, "sigma_foc_rad must be > 0");
  if (!std::isfinite(border_px) || border_px < 0.0)
    return common::invalid(why, "border_px must be >= 0");
  if (!std::isfinite(min_depth_m) || min_depth_m <= 0.0)
    return common::invalid(why, "min_depth_m must be > 0");
  if (!std::isfinite(min_facing_cos) || min_facing_cos < -1.0 || min_facing_cos > 1.0)
    return common::invalid(why, "min_facing_cos must be in [-1, 1]");
  return true;
}

double MvsHeuristics::parallaxScore(double alpha_rad) const {
  const double d = alpha_rad - config_.alpha0_rad;
  return std::exp(-d * d / (2.0 * config_.sigma_prx_rad * config_.sigma_prx_rad));
}

double MvsHeuristics::relativeDistanceScore(double dist_src_m, double dist_ref_m) {
  if (!(dist_src_m > 0.0) || !(dist_ref_m > 0.0)) return 0.0;
  return std::min(dist_src_m, dist_ref_m) / std::max(dist_src_m, dist_ref_m);
}

double MvsHeuristics::focusScore(double beta_rad) const {
  return std::exp(-beta_rad * beta_rad / (2.0 * config_.sigma_foc_rad * config_.sigma_foc_rad));
}

double MvsHeuristics::parallaxAngle(const Eigen::Vector3d& p_W, const Eigen::Vector3d& c_ref_W,
                                    const Eigen::Vector3d& c_src_W) {
  const Eigen::Vector3d a = c_ref_W - p_W;
  const Eigen::Vector3d b = c_src_W - p_W;
  // atan2 of |a x b| and a.b is accurate for small and large angles alike.
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

double MvsHeuristics::focusAngle(const Transform& T_W_C, const Eigen::Vector3d& p_W) {
  const Eigen::Vector3d axis_W = T_W_C.linear().col(2);
  const Eigen::Vector3d ray_W = p_W - T_W_C.translation();
  return std::atan2(axis_W.cross(ray_W).norm(), axis_W.dot(ray_W));
}

bool MvsHeuristics::isVisible(const Transform& T_W_C, const PinholeCamera& camera,
                              const Eigen::Vector3d& p_W, const Eigen::Vector3d* normal_W) const {
  const Eigen::Vector3d p_C = T_W_C.inverse(Eigen::Isometry) * p_W;
  Eigen::Vector2d uv;
  if (!camera.projectToImage(p_C, &uv, config_.border_px, config_.min_depth_m)) return false;
  if (normal_W != nullptr) {
    const Eigen::Vector3d to_cam = (T_W_C.translation() - p_W).normalized();
    const double n = normal_W->norm();
    if (n > 0.0 && to_cam.dot(*normal_W) / n <= config_.min_facing_cos) return false;
  }
  return true;
}

double MvsHeuristics::sourceScore(const Transform& T_W_src, const Transform& T_W_ref,
                                  const PinholeCamera& camera, const Eigen::Vector3d& p_W,
                                  const Eigen::Vector3d* normal_W) const {
  if (!isVisible(T_W_src, camera, p_W, normal_W) || !isVisible(T_W_ref, camera, p_W, normal_W))
    return 0.0;
  const Eigen::Vector3d c_src = T_W_src.translation();
  const Eigen::Vector3d c_ref = T_W_ref.translation();
  const double f_prx = parallaxScore(parallaxAngle(p_W, c_ref, c_src));
  const double f_rd = relativeDistanceScore((p_W - c_src).norm(), (p_W - c_ref).norm());
  const double f_foc = focusScore(focusAngle(T_W_src, p_W));
  return f_prx * f_rd * f_foc;
}

}  // namespace common
}  // namespace active_mvs
