#include "active_mvs/slam/noisy_pose_model.h"

#include <cmath>

#include "active_mvs/common/validation.h"

namespace active_mvs {
namespace slam {

bool NoisyPoseModel::Config::isValid(std::string* why) const {
  const double v[] = {drift_m_per_sqrt_m, yaw_drift_rad_per_sqrt_m, noise_m, noise_rad};
  for (double x : v)
    if (!(x >= 0.0 && std::isfinite(x)))
      return common::invalid(why,
                             "drift_m_per_sqrt_m, yaw_drift_rad_per_sqrt_m, noise_m and "
                             "noise_rad must be finite and >= 0");
  return true;
}

NoisyPoseModel::NoisyPoseModel(const Config& config) : config_(config), rng_(config.seed) {}

common::Transform NoisyPoseModel::apply(const common::Transform& T_W_C_true) {
  const Eigen::Vector3d p = T_W_C_true.translation();
  if (!started_) {
    started_ = true;
    origin_W_ = p;
    last_p_W_ = p;
  }
  const double s = std::sqrt((p - last_p_W_).norm());
  last_p_W_ = p;
  for (int a = 0; a < 3; ++a) drift_t_[a] += config_.drift_m_per_sqrt_m * s * normal_(rng_);
  drift_yaw_ += config_.yaw_drift_rad_per_sqrt_m * s * normal_(rng_);
  // drift_ = translate(drift_t) * rotate_about_origin(yaw).
  common::Transform R = common::Transform::Identity();
  R.linear() = Eigen::AngleAxisd(drift_yaw_, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  R.translation() = origin_W_ - R.linear() * origin_W_;
  drift_ = R;
  drift_.translation() += drift_t_;
  common::Transform noise = common::Transform::Identity();
  const Eigen::Vector3d w(normal_(rng_), normal_(rng_), normal_(rng_));
  const Eigen::Vector3d t(normal_(rng_), normal_(rng_), normal_(rng_));
  noise.linear() = common::expSO3(config_.noise_rad * w);
  common::Transform out = drift_ * T_W_C_true * noise;  // rotation noise in the camera frame
  out.translation() += config_.noise_m * t;             // position noise in the world frame
  return out;
}

}  // namespace slam
}  // namespace active_mvs
