/// \file
/// Rigid-body dynamics of a multirotor in Bullet: rotor speeds (with a first-order motor
/// lag) produce thrusts and torques; gravity, linear and angular drag; collisions with a
/// static triangle mesh (the scene) and a ground plane. Bullet stays inside the .cpp.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "active_mvs/common/se3.h"
#include "active_mvs/sim/vehicle_model.h"

namespace active_mvs {
namespace sim {

/// Full state of the vehicle. Frames: world W (ENU, z up), body B (base_link).
struct VehicleState {
  Eigen::Vector3d p_W = Eigen::Vector3d::Zero();  ///< Position of base_link [m].
  Eigen::Quaterniond q_W_B = Eigen::Quaterniond::Identity();
  Eigen::Vector3d v_W = Eigen::Vector3d::Zero();      ///< Linear velocity [m/s].
  Eigen::Vector3d omega_B = Eigen::Vector3d::Zero();  ///< Angular velocity in body axes [rad/s].
  std::vector<double> rotor_speeds_rad_s;             ///< Actual (lagged) rotor speeds.

  common::Transform T_W_B() const;
};

/// Static collision geometry in world coordinates (the scene's triangles).
struct CollisionMesh {
  std::vector<Eigen::Vector3f> vertices_W;
  std::vector<Eigen::Vector3i> triangles;  ///< Vertex indices, any winding.
  bool empty() const { return triangles.empty(); }
  /// Indices in range and coordinates finite; names the first bad triangle in *why.
  bool isValid(std::string* why) const;
};

/// One contact between the vehicle and the scene or the ground.
struct CollisionEvent {
  double time_s = 0.0;
  Eigen::Vector3d p_W = Eigen::Vector3d::Zero();       ///< Contact point on the obstacle.
  Eigen::Vector3d normal_W = Eigen::Vector3d::Zero();  ///< Obstacle normal, towards the vehicle.
  double distance_m = 0.0;                             ///< Signed; < 0 is penetration.
  bool with_ground = false;
};

/// Bullet world with one dynamic body (the vehicle). Not thread safe; deterministic: the
/// same inputs give bit-identical states (fixed steps, seeded disturbance).
class VehicleDynamics {
 public:
  struct Config {
    double gravity_m_s2 = 9.81;
    bool ground_plane = true;  ///< A static plane z = ground_height_m.
    double ground_height_m = 0.0;
    /// A contact point closer than this counts as a collision [m].
    double contact_distance_m = 0.005;
    /// Random force disturbance (per axis, per step, Gaussian) [N]; 0 = none.
    double disturbance_force_stddev_N = 0.0;
    uint64_t seed = 1;
    bool isValid(std::string* why) const;
  };

  /// The vehicle starts at `initial` (rotor speeds: given ones, or hover if empty).
  VehicleDynamics(const VehicleModel& model, const Config& config, const CollisionMesh& scene,
                  const VehicleState& initial);
  ~VehicleDynamics();
  VehicleDynamics(const VehicleDynamics&) = delete;
  VehicleDynamics& operator=(const VehicleDynamics&) = delete;

  /// Commanded rotor speeds [rad/s], one per rotor; clipped to [0, max]. Non-finite
  /// values are replaced by 0 (asserts the size).
  void setRotorSpeedCommands(const std::vector<double>& speeds_rad_s);
  /// Advances by dt_s: motor lag, forces, one Bullet step, contact check. Returns true if
  /// the vehicle touches an obstacle after the step (see lastContact()).
  bool step(double dt_s);

  const VehicleState& state() const { return state_; }
  /// Sim time integrated so far [s].
  double time_s() const { return time_s_; }
  /// The deepest contact of the last step that touched something.
  const CollisionEvent& lastContact() const { return last_contact_; }
  const VehicleModel& model() const { return model_; }

 private:
  struct Bullet;
  void readState();

  VehicleModel model_;
  Config config_;
  VehicleState state_;
  std::vector<double> commands_rad_s_;
  double time_s_ = 0.0;
  CollisionEvent last_contact_;
  std::unique_ptr<Bullet> bullet_;
};

}  // namespace sim
}  // namespace active_mvs
