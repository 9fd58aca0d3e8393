/// \file
/// The ground-truth-with-noise mode of slam_node (issue 14): true camera poses corrupted by
/// a drift that grows with the distance flown (a random walk of position and yaw, as the
/// drift of a visual odometry) and white noise per frame, for controlled experiments on how
/// pose error reaches the model. Seeded: the same flight gives the same poses.
#pragma once

#include <cstdint>
#include <random>
#include <string>

#include "active_mvs/common/se3.h"

namespace active_mvs {
namespace slam {

/// Drift and noise on true poses. Not thread safe.
class NoisyPoseModel {
 public:
  struct Config {
    double drift_m_per_sqrt_m = 0.01;  ///< position random walk: std per axis per sqrt(m flown)
    double yaw_drift_rad_per_sqrt_m = 0.0005;  ///< yaw random walk: std per sqrt(m flown)
    double noise_m = 0.005;                    ///< white position noise per frame, std per axis
    double noise_rad = 0.001;                  ///< white rotation noise per frame, std per axis
    std::uint32_t seed = 1;
    bool isValid(std::string* why = nullptr) const;
  };

  explicit NoisyPoseModel(const Config& config);

  /// The noisy pose of a camera at T_W_C_true; the drift advances by the distance from the
  /// previous call's true pose. The drift rotates about the first pose's position (where
  /// the estimate is exact).
  common::Transform apply(const common::Transform& T_W_C_true);

  /// The drift so far (T_W_noisy_W_true, without the white noise).
  const common::Transform& drift() const { return drift_; }

 private:
  Config config_;
  std::mt19937 rng_;
  std::normal_distribution<double> normal_{0.0, 1.0};
  bool started_ = false;
  Eigen::Vector3d last_p_W_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d origin_W_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d drift_t_ = Eigen::Vector3d::Zero();
  double drift_yaw_ = 0.0;
  common::Transform drift_ = common::Transform::Identity();
};

}  // namespace slam
}  // namespace active_mvs
