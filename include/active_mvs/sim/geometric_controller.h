/// \file
/// Geometric tracking controller on SE(3) (Lee, Leok & McClamroch, "Geometric tracking
/// control of a quadrotor UAV on SE(3)", CDC 2010) with a least-squares allocation from
/// the body wrench to the rotor speeds of a multirotor.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "active_mvs/sim/vehicle_dynamics.h"
#include "active_mvs/sim/vehicle_model.h"

namespace active_mvs {
namespace sim {

/// A reference point of the flat outputs: position, its derivatives, yaw and yaw rate.
struct FlatReference {
  Eigen::Vector3d p_W = Eigen::Vector3d::Zero();
  Eigen::Vector3d v_W = Eigen::Vector3d::Zero();
  Eigen::Vector3d a_W = Eigen::Vector3d::Zero();
  double yaw_rad = 0.0;
  double yaw_rate_rad_s = 0.0;
};

/// Lee et al. 2010: f = m (-k_x e_x - k_v e_v + g e3 + a_d + (c/m) v_d) . R e3 (their Eq.
/// 15 with gains normalised by the mass, plus a feed-forward of the model's linear drag c), R_d
/// from b3_d = f_W/|f_W| and the yaw heading (Eq. 16-17), M = J (-k_R e_R - k_w e_w) + w x J w (Eq.
/// 16, gains normalised by the inertia, the small feed-forward term of the desired angular
/// acceleration omitted). Stateless apart from its configuration; thread safe for const use.
class GeometricController {
 public:
  struct Config {
    Eigen::Vector3d position_gain = Eigen::Vector3d(8.0, 8.0, 8.0);         ///< k_x [1/s^2].
    Eigen::Vector3d velocity_gain = Eigen::Vector3d(6.0, 6.0, 6.0);         ///< k_v [1/s].
    Eigen::Vector3d attitude_gain = Eigen::Vector3d(220.0, 220.0, 30.0);    ///< k_R [1/s^2].
    Eigen::Vector3d angular_rate_gain = Eigen::Vector3d(28.0, 28.0, 11.0);  ///< k_w [1/s].
    double max_tilt_rad = 0.6;  ///< Limit on the angle between b3_d and the vertical.
    double gravity_m_s2 = 9.81;
    bool isValid(std::string* why) const;
  };

  GeometricController(const VehicleModel& model, const Config& config);

  /// Body wrench (thrust along z_B [N], torque in body axes [N m]) tracking `reference`.
  Eigen::Vector4d wrench(const VehicleState& state, const FlatReference& reference) const;
  /// Rotor speeds [rad/s] realising `wrench` in the least-squares sense, clipped to the
  /// rotor limits.
  std::vector<double> allocate(const Eigen::Vector4d& wrench) const;
  /// wrench() then allocate().
  std::vector<double> rotorSpeeds(const VehicleState& state, const FlatReference& reference) const {
    return allocate(wrench(state, reference));
  }

 private:
  VehicleModel model_;
  Config config_;
  Eigen::MatrixXd allocation_pinv_;  ///< N x 4.
};

}  // namespace sim
}  // namespace active_mvs
