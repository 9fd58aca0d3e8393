#include <cmath>
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

#include "active_mvs/common/se3.h"
#include "active_mvs/sim/vehicle_model.h"

namespace active_mvs {
namespace sim {
namespace {

const std::string kUrdf = std::string(AMVS_URDF_DIR) + "/hexacopter.urdf";

std::string readFile(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string replaced(std::string text, const std::string& from, const std::string& to) {
  const size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}

std::string replacedAll(std::string text, const std::string& from, const std::string& to) {
  for (size_t at = text.find(from); at != std::string::npos; at = text.find(from, at + to.size()))
    text.replace(at, from.size(), to);
  return text;
}

TEST(VehicleModel, LoadsTheHexacopter) {
  VehicleModel m;
  std::string why;
  ASSERT_TRUE(loadVehicleModelFromUrdfFile(kUrdf, &m, &why)) << why;
  EXPECT_EQ(m.name, "hexacopter");
  ASSERT_EQ(m.rotors.size(), 6u);
  EXPECT_NEAR(m.mass_kg, 1.53, 1e-9);
  // Body inertia plus six 5 g rotors at 0.215 m: Izz grows by 6 * 0.005 * 0.215^2.
  EXPECT_NEAR(m.inertia_kgm2(2, 2), 0.0977 + 6 * 0.005 * 0.215 * 0.215 + 6 * 4.26e-05, 1e-6);
  EXPECT_NEAR(m.inertia_kgm2(0, 1), 0.0, 1e-9);
  const int spins[6] = {1, -1, 1, -1, 1, -1};
  for (int i = 0; i < 6; ++i) {
    EXPECT_EQ(m.rotors[i].spin_direction, spins[i]) << i;
    EXPECT_NEAR(m.rotors[i].p_B.head<2>().norm(), 0.215, 1e-5) << i;
    const double angle = std::atan2(m.rotors[i].p_B.y(), m.rotors[i].p_B.x());
    EXPECT_NEAR(std::remainder(angle - (30.0 + 60.0 * i) * M_PI / 180.0, 2 * M_PI), 0.0, 1e-5) << i;
  }
  EXPECT_DOUBLE_EQ(m.thrust_coefficient_Ns2, 8.54858e-06);
  EXPECT_DOUBLE_EQ(m.max_rotor_speed_rad_s, 838.0);
  EXPECT_NEAR(m.hoverRotorSpeed(), 541.0, 2.0);
  EXPECT_NEAR(m.baselineM(), 0.11, 1e-9);
  // Both cameras: optical axis pitched 5 degrees down, image x to the body's right.
  const Eigen::Matrix3d R_expected = common::R_body_optical(5.0 * M_PI / 180.0);
  EXPECT_LT((m.T_B_Cl.linear() - R_expected).norm(), 1e-6);
  EXPECT_LT((m.T_B_Cr.linear() - R_expected).norm(), 1e-6);
  const Eigen::Vector3d z_B = m.T_B_Cl.linear().col(2);
  EXPECT_NEAR(std::asin(-z_B.z()), 5.0 * M_PI / 180.0, 1e-9);
  EXPECT_GT(m.T_B_Cl.translation().y(), m.T_B_Cr.translation().y());  // left is +y
  EXPECT_EQ(m.collision.type, CollisionShape::Type::kCylinder);
  EXPECT_NEAR(m.collision.half_extents_m.x(), 0.32, 1e-12);
  std::string invalid;
  EXPECT_TRUE(m.isValid(&invalid)) << invalid;
}

TEST(VehicleModel, CameraPitchCanBeSetForTheWholeRig) {
  VehicleModel m;
  std::string why;
  ASSERT_TRUE(loadVehicleModelFromUrdfFile(kUrdf, &m, &why)) << why;
  EXPECT_NEAR(m.cameraPitchDownRad(), 5.0 * M_PI / 180.0, 1e-9);
  const Eigen::Vector3d centre = 0.5 * (m.T_B_Cl.translation() + m.T_B_Cr.translation());
  ASSERT_TRUE(m.setCameraPitchDown(20.0 * M_PI / 180.0));
  // The rig of the paper's baselines: both cameras 20 degrees down, as the optical frame of a
  // 20 degree mount, the pair's middle and baseline unchanged.
  const Eigen::Matrix3d R_expected = common::R_body_optical(20.0 * M_PI / 180.0);
  EXPECT_LT((m.T_B_Cl.linear() - R_expected).norm(), 1e-9);
  EXPECT_LT((m.T_B_Cr.linear() - R_expected).norm(), 1e-9);
  EXPECT_NEAR(m.cameraPitchDownRad(), 20.0 * M_PI / 180.0, 1e-9);
  EXPECT_LT((0.5 * (m.T_B_Cl.translation() + m.T_B_Cr.translation()) - centre).norm(), 1e-12);
  EXPECT_NEAR(m.baselineM(), 0.11, 1e-9);
  EXPECT_FALSE(m.setCameraPitchDown(M_PI / 2));
  EXPECT_FALSE(m.setCameraPitchDown(std::nan("")));
  EXPECT_TRUE(m.isValid(&why)) << why;
}

TEST(VehicleModel, MissingFileNamesThePath) {
  VehicleModel m;
  std::string why;
  EXPECT_FALSE(loadVehicleModelFromUrdfFile("/nonexistent/copter.urdf", &m, &why));
  EXPECT_NE(why.find("/nonexistent/copter.urdf"), std::string::npos) << why;
}

TEST(VehicleModel, MalformedInputsNameTheField) {
  const std::string xml = readFile(kUrdf);
  ASSERT_FALSE(xml.empty());
  VehicleModel m;
  std::string why;
  EXPECT_FALSE(loadVehicleModelFromUrdfString("<robot name='x'><link", "bad.urdf", &m, &why));
  EXPECT_NE(why.find("bad.urdf"), std::string::npos) << why;

  EXPECT_FALSE(loadVehicleModelFromUrdfString(
      replaced(xml, "thrust_coefficient=\"8.54858e-06\"", "thrust_coefficient=\"fast\""), "t.urdf",
      &m, &why));
  EXPECT_NE(why.find("thrust_coefficient"), std::string::npos) << why;

  EXPECT_FALSE(loadVehicleModelFromUrdfString(replaced(xml, "motor_time_constant=\"0.025\"", ""),
                                              "t.urdf", &m, &why));
  EXPECT_NE(why.find("motor_time_constant"), std::string::npos) << why;

  EXPECT_FALSE(loadVehicleModelFromUrdfString(
      replacedAll(xml, "camera_right_optical\"", "camera_right_x\""), "t.urdf", &m, &why));
  EXPECT_NE(why.find("camera_right_optical"), std::string::npos) << why;

  EXPECT_FALSE(loadVehicleModelFromUrdfString(
      replaced(xml, "<axis xyz=\"0 0 -1\"/><limit effort=\"10\" velocity=\"838\"/>",
               "<axis xyz=\"1 0 0\"/><limit effort=\"10\" velocity=\"838\"/>"),
      "t.urdf", &m, &why));
  EXPECT_NE(why.find("rotor_1_joint"), std::string::npos) << why;

  // Too weak: hover needs more than the rotor limit.
  EXPECT_FALSE(loadVehicleModelFromUrdfString(
      replaced(xml, "<mass value=\"1.5\"/>", "<mass value=\"4.5\"/>"), "t.urdf", &m, &why));
  EXPECT_NE(why.find("hover"), std::string::npos) << why;
}

}  // namespace
}  // namespace sim
}  // namespace active_mvs
