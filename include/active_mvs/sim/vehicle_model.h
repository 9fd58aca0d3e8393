/// \file
/// The multirotor's physical description (mass, inertia, rotors, cameras, collision shape),
/// loaded from URDF with urdfdom. See urdf/hexacopter.urdf and docs/simulator.md for the
/// conventions the loader expects.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "active_mvs/common/se3.h"

namespace active_mvs {
namespace sim {

/// One rotor: its centre in base_link and its spin direction.
struct Rotor {
  std::string name;                               ///< URDF joint name.
  Eigen::Vector3d p_B = Eigen::Vector3d::Zero();  ///< Rotor centre in base_link [m].
  /// +1: spins counter-clockwise seen from above (angular velocity along +z_B); -1: clockwise.
  /// The reaction torque on the body is -spin_direction * k_m * F about z_B.
  int spin_direction = 1;
};

/// Collision shape of the vehicle, centred at the base_link origin.
struct CollisionShape {
  enum class Type { kCylinder, kBox, kSphere };
  Type type = Type::kCylinder;
  /// Cylinder: (radius, radius, half length); box: half extents; sphere: (radius, -, -) [m].
  Eigen::Vector3d half_extents_m = Eigen::Vector3d(0.32, 0.32, 0.08);
};

/// A rigid multirotor with thrust F_i = k_f w_i^2 along +z_B at each rotor and reaction
/// torque -s_i k_m F_i about z_B. The mass centre is the base_link origin.
struct VehicleModel {
  std::string name;
  double mass_kg = 1.53;
  /// Inertia about the mass centre in base_link axes [kg m^2].
  Eigen::Matrix3d inertia_kgm2 = Eigen::Vector3d(0.0348, 0.0459, 0.0977).asDiagonal();
  std::vector<Rotor> rotors;
  double thrust_coefficient_Ns2 = 8.54858e-06;  ///< k_f [N s^2].
  double moment_coefficient_m = 0.016;          ///< k_m [m].
  double motor_time_constant_s = 0.025;         ///< First-order lag of the rotor speed.
  double max_rotor_speed_rad_s = 838.0;
  double linear_drag_coefficient_Ns_m = 0.25;   ///< F_drag = -c v_W.
  double angular_drag_coefficient_Nms = 0.002;  ///< tau_drag = -c omega.
  CollisionShape collision;
  common::Transform T_B_Cl = common::Transform::Identity();  ///< Left optical frame in base_link.
  common::Transform T_B_Cr = common::Transform::Identity();  ///< Right optical frame in base_link.

  /// Positive, finite values, at least 4 rotors, a full-rank control allocation, cameras
  /// valid, and a hover within the rotor speed limit; names the broken field in *why.
  bool isValid(std::string* why) const;
  /// Rotor speed [rad/s] at which the rotors together carry the weight under gravity g.
  double hoverRotorSpeed(double gravity_m_s2 = 9.81) const;
  /// Stereo baseline |t_Cl - t_Cr| [m].
  double baselineM() const;
  /// How far the cameras look below the horizon [rad]: the left optical axis against the
  /// body's x-y plane (positive: down).
  double cameraPitchDownRad() const;
  /// Turns both cameras about the body's y axis, around the middle of the pair, until they
  /// look pitch_down_rad below the horizon (the rig of the paper's baselines is pitched 20
  /// degrees where its own planner's is 5). False for a pitch outside (-90, 90) degrees.
  bool setCameraPitchDown(double pitch_down_rad);
  /// The 4 x N matrix A mapping squared rotor speeds w^2 [rad^2/s^2] to the body wrench
  /// (thrust along z_B [N], torque about x_B, y_B, z_B [N m]).
  Eigen::Matrix<double, 4, Eigen::Dynamic> allocationMatrix() const;
};

/// Parses a URDF file into *model (see urdf/hexacopter.urdf for the conventions). On any
/// error returns false and names the file and the element or attribute in *why.
bool loadVehicleModelFromUrdfFile(const std::string& path, VehicleModel* model, std::string* why);

/// As loadVehicleModelFromUrdfFile, from XML text; source names it in error messages.
bool loadVehicleModelFromUrdfString(const std::string& xml, const std::string& source,
                                    VehicleModel* model, std::string* why);

}  // namespace sim
}  // namespace active_mvs
