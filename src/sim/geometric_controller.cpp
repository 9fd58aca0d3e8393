#include "active_mvs/sim/geometric_controller.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include <Eigen/Geometry>
#include <Eigen/QR>

#include "active_mvs/common/validation.h"

namespace active_mvs {
namespace sim {

namespace {
bool positive(const Eigen::Vector3d& v) { return v.allFinite() && v.minCoeff() > 0.0; }
Eigen::Vector3d vee(const Eigen::Matrix3d& S) { return Eigen::Vector3d(S(2, 1), S(0, 2), S(1, 0)); }
}  // namespace

bool GeometricController::Config::isValid(std::string* why) const {
  std::ostringstream err;
  if (!positive(position_gain))
    err << "position_gain must be > 0";
  else if (!positive(velocity_gain))
    err << "velocity_gain must be > 0";
  else if (!positive(attitude_gain))
    err << "attitude_gain must be > 0";
  else if (!positive(angular_rate_gain))
    err << "angular_rate_gain must be > 0";
  else if (!(max_tilt_rad > 0.0 && max_tilt_rad < 1.5))
    err << "max_tilt_rad must be in (0, 1.5)";
  else if (!(std::isfinite(gravity_m_s2) && gravity_m_s2 > 0.0))
    err << "gravity_m_s2 must be > 0";
  if (err.str().empty()) return true;
  return common::invalid(why, err.str());
}

GeometricController::GeometricController(const VehicleModel& model, const Config& config)
    : model_(model), config_(config) {
  const Eigen::MatrixXd A = model_.allocationMatrix();
  allocation_pinv_ = A.completeOrthogonalDecomposition().pseudoInverse();
}

Eigen::Vector4d GeometricController::wrench(const VehicleState& state,
                                            const FlatReference& reference) const {
  const Eigen::Matrix3d R = state.q_W_B.toRotationMatrix();
  const Eigen::Vector3d e3 = Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d e_x = state.p_W - reference.p_W;
  const Eigen::Vector3d e_v = state.v_W - reference.v_W;

  // Desired acceleration (thrust direction), with the tilt limited.
  Eigen::Vector3d a_cmd = -config_.position_gain.cwiseProduct(e_x) -
                          config_.velocity_gain.cwiseProduct(e_v) + config_.gravity_m_s2 * e3 +
                          reference.a_W +
                          (model_.linear_drag_coefficient_Ns_m / model_.mass_kg) * reference.v_W;
  a_cmd.z() = std::max(a_cmd.z(), 0.2 * config_.gravity_m_s2);
  const double horizontal = a_cmd.head<2>().norm();
  const double max_horizontal = a_cmd.z() * std::tan(config_.max_tilt_rad);
  if (horizontal > max_horizontal) a_cmd.head<2>() *= max_horizontal / horizontal;

  const double thrust_N = model_.mass_kg * a_cmd.dot(R * e3);
  const Eigen::Vector3d b3_d = a_cmd.normalized();
  const Eigen::Vector3d b1_c(std::cos(reference.yaw_rad), std::sin(reference.yaw_rad), 0.0);
  Eigen::Vector3d b2_d = b3_d.cross(b1_c);
  if (b2_d.norm() < 1e-6) b2_d = b3_d.cross(R.col(0));  // heading along b3_d: keep the current one
  b2_d.normalize();
  const Eigen::Vector3d b1_d = b2_d.cross(b3_d);
  Eigen::Matrix3d R_d;
  R_d << b1_d, b2_d, b3_d;

  const Eigen::Vector3d e_R = 0.5 * vee(R_d.transpose() * R - R.transpose() * R_d);
  // Desired angular velocity: the yaw rate about the world vertical, seen in the desired frame.
  const Eigen::Vector3d omega_d = R_d.transpose() * (reference.yaw_rate_rad_s * e3);
  const Eigen::Vector3d e_omega = state.omega_B - R.transpose() * R_d * omega_d;
  const Eigen::Matrix3d& J = model_.inertia_kgm2;
  const Eigen::Vector3d angular_acc =
      -config_.attitude_gain.cwiseProduct(e_R) - config_.angular_rate_gain.cwiseProduct(e_omega);
  const Eigen::Vector3d torque = J * angular_acc + state.omega_B.cross(J * state.omega_B);
  Eigen::Vector4d w;
  w << thrust_N, torque;
  return w;
}

std::vector<double> GeometricController::allocate(const Eigen::Vector4d& wrench) const {
  const Eigen::VectorXd w2 = allocation_pinv_ * wrench;
  const double max2 = model_.max_rotor_speed_rad_s * model_.max_rotor_speed_rad_s;
  std::vector<double> speeds(static_cast<size_t>(w2.size()));
  for (int i = 0; i < w2.size(); ++i) speeds[i] = std::sqrt(std::clamp(w2[i], 0.0, max2));
  return speeds;
}

}  // namespace sim
}  // namespace active_mvs
