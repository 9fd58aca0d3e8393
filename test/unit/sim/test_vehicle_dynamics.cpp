#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "active_mvs/sim/vehicle_dynamics.h"
#include "active_mvs/sim/vehicle_model.h"

#include "vehicle_test_util.h"

namespace active_mvs {
namespace sim {
namespace {

VehicleState hoverAt(const Eigen::Vector3d& p_W) {
  VehicleState s;
  s.p_W = p_W;
  return s;
}

// A vertical wall x = x0 (two triangles), y in [-5, 5], z in [0, 5].
CollisionMesh wallAt(double x0) {
  CollisionMesh mesh;
  const float x = static_cast<float>(x0);
  mesh.vertices_W = {{x, -5.f, 0.f}, {x, 5.f, 0.f}, {x, 5.f, 5.f}, {x, -5.f, 5.f}};
  mesh.triangles = {{0, 1, 2}, {0, 2, 3}};
  return mesh;
}

TEST(VehicleDynamics, HoverThrustBalancesGravity) {
  const VehicleModel model = loadTestVehicleModel();
  VehicleDynamics::Config config;
  VehicleDynamics dyn(model, config, CollisionMesh(), hoverAt({0, 0, 2}));
  const double w_hover = model.hoverRotorSpeed(config.gravity_m_s2);
  // 6 k_f w^2 = m g
  EXPECT_NEAR(6 * model.thrust_coefficient_Ns2 * w_hover * w_hover, model.mass_kg * 9.81, 1e-9);
  dyn.setRotorSpeedCommands(std::vector<double>(6, w_hover));
  for (int i = 0; i < 400; ++i) EXPECT_FALSE(dyn.step(0.005));
  EXPECT_NEAR(dyn.state().p_W.z(), 2.0, 1e-3);
  EXPECT_LT(dyn.state().v_W.norm(), 1e-3);
  EXPECT_LT(dyn.state().omega_B.norm(), 1e-6);  // the spin directions cancel the yaw torques
}

TEST(VehicleDynamics, FallsWithoutThrustAndLagsTheMotors) {
  const VehicleModel model = loadTestVehicleModel();
  VehicleDynamics dyn(model, VehicleDynamics::Config(), CollisionMesh(), hoverAt({0, 0, 10}));
  const double w0 = model.hoverRotorSpeed();
  dyn.setRotorSpeedCommands(std::vector<double>(6, 0.0));
  // After one time constant the rotor speed has decayed to exp(-1) of its start.
  const int steps = static_cast<int>(std::round(model.motor_time_constant_s / 0.001));
  for (int i = 0; i < steps; ++i) dyn.step(0.001);
  EXPECT_NEAR(dyn.state().rotor_speeds_rad_s[0], w0 * std::exp(-1.0), 1.0);
  for (int i = 0; i < 975; ++i) dyn.step(0.001);
  // 1 s later: nearly free fall (the thrust decays within ~0.1 s; drag is small).
  EXPECT_LT(dyn.state().v_W.z(), -8.0);
  EXPECT_GT(dyn.state().v_W.z(), -9.81);
}

TEST(VehicleDynamics, StepInThrustAcceleratesUpwards) {
  const VehicleModel model = loadTestVehicleModel();
  VehicleDynamics dyn(model, VehicleDynamics::Config(), CollisionMesh(), hoverAt({0, 0, 2}));
  const double w = 1.1 * model.hoverRotorSpeed();
  dyn.setRotorSpeedCommands(std::vector<double>(6, w));
  for (int i = 0; i < 200; ++i) dyn.step(0.005);  // 1 s
  const double a_expected = 6 * model.thrust_coefficient_Ns2 * w * w / model.mass_kg - 9.81;
  // v(1 s) = a (1 - tau (1 - e^{-1/tau}) ...) ~ a (1 - tau) less drag
  EXPECT_NEAR(dyn.state().v_W.z(), a_expected * (1.0 - model.motor_time_constant_s),
              0.15 * a_expected);
  EXPECT_GT(dyn.state().p_W.z(), 2.0 + 0.3 * a_expected * 0.5);
}

TEST(VehicleDynamics, DifferentialThrustRollsAndYaws) {
  const VehicleModel model = loadTestVehicleModel();
  const double w = model.hoverRotorSpeed();
  {  // Faster left rotors (+y) roll the body about +x... right side down: omega_x < 0? no:
    // thrust on +y side gives torque y F > 0 about +x.
    VehicleDynamics dyn(model, VehicleDynamics::Config(), CollisionMesh(), hoverAt({0, 0, 5}));
    std::vector<double> cmd(6, w);
    for (int i = 0; i < 6; ++i)
      if (model.rotors[i].p_B.y() > 0.01) cmd[i] *= 1.02;
    dyn.setRotorSpeedCommands(cmd);
    for (int i = 0; i < 40; ++i) dyn.step(0.005);
    EXPECT_GT(dyn.state().omega_B.x(), 0.05);
  }
  {  // Faster clockwise rotors: their reaction torque turns the body counter-clockwise.
    VehicleDynamics dyn(model, VehicleDynamics::Config(), CollisionMesh(), hoverAt({0, 0, 5}));
    std::vector<double> cmd(6, w);
    for (int i = 0; i < 6; ++i)
      if (model.rotors[i].spin_direction < 0) cmd[i] *= 1.05;
    dyn.setRotorSpeedCommands(cmd);
    for (int i = 0; i < 40; ++i) dyn.step(0.005);
    EXPECT_GT(dyn.state().omega_B.z(), 0.01);
    EXPECT_NEAR(dyn.state().omega_B.x(), 0.0, 1e-6);
  }
}

TEST(VehicleDynamics, WallStopsTheVehicleAndReportsTheContact) {
  const VehicleModel model = loadTestVehicleModel();
  VehicleState start = hoverAt({0, 0, 2});
  start.v_W = Eigen::Vector3d(2.0, 0, 0);
  VehicleDynamics dyn(model, VehicleDynamics::Config(), wallAt(1.0), start);
  CollisionEvent first_contact;
  bool first_contact_set = false;
  dyn.setRotorSpeedCommands(std::vector<double>(6, model.hoverRotorSpeed()));
  // Open loop, the vehicle tips over against the wall (friction at the contact); it
  // must still never pass through it: its centre stays in front, penetration stays small.
  bool touched = false;
  double min_distance = 1.0;
  for (int i = 0; i < 400; ++i) {
    if (dyn.step(0.005)) {
      touched = true;
      min_distance = std::min(min_distance, dyn.lastContact().distance_m);
      if (!first_contact_set) {
        first_contact = dyn.lastContact();
        first_contact_set = true;
      }
    }
    ASSERT_LT(dyn.state().p_W.x(), 1.0 - 0.05) << "step " << i;
  }
  EXPECT_GT(min_distance, -0.03);
  ASSERT_TRUE(first_contact_set);
  EXPECT_NEAR(first_contact.p_W.x(), 1.0, 0.02);
  EXPECT_LT(first_contact.normal_W.x(), -0.9);  // the wall pushes back along -x
  EXPECT_FALSE(first_contact.with_ground);
  EXPECT_TRUE(touched);
}

TEST(VehicleDynamics, GroundContactIsFlagged) {
  const VehicleModel model = loadTestVehicleModel();
  VehicleDynamics dyn(model, VehicleDynamics::Config(), CollisionMesh(), hoverAt({0, 0, 0.5}));
  dyn.setRotorSpeedCommands(std::vector<double>(6, 0.0));
  bool touched = false;
  for (int i = 0; i < 400 && !touched; ++i) touched = dyn.step(0.005);
  ASSERT_TRUE(touched);
  EXPECT_TRUE(dyn.lastContact().with_ground);
  for (int i = 0; i < 200; ++i) dyn.step(0.005);
  EXPECT_GT(dyn.state().p_W.z(), 0.0);  // resting on the ground, not below it
}

TEST(CollisionMesh, RejectsBadIndices) {
  CollisionMesh mesh = wallAt(1.0);
  std::string why;
  EXPECT_TRUE(mesh.isValid(&why));
  mesh.triangles.push_back({0, 1, 7});
  EXPECT_FALSE(mesh.isValid(&why));
  EXPECT_NE(why.find("triangle 2"), std::string::npos) << why;
}

}  // namespace
}  // namespace sim
}  // namespace active_mvs
