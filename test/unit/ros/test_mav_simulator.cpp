#include <cmath>
#include <limits>

#include <gtest/gtest.h>

#include "active_mvs/ros/mav_simulator.h"

namespace {

TEST(MavSimulatorConfig, MotionBlurIsOffByDefaultAndItsParametersAreChecked) {
  active_mvs::MavSimulatorServer::Config c;
  c.scene_path = "scene.yaml";  // only the paths have no default
  c.urdf_path = "vehicle.urdf";
  std::string why;
  EXPECT_EQ(c.motion_blur_exposure_s, 0.0);
  EXPECT_TRUE(c.isValid(&why)) << why;
  c.motion_blur_exposure_s = 0.01;
  EXPECT_TRUE(c.isValid(&why)) << why;
  c.motion_blur_exposure_s = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(c.isValid(&why));
  EXPECT_NE(why.find("motion_blur/exposure_s"), std::string::npos) << why;
  c.motion_blur_exposure_s = 0.01;
  c.motion_blur_samples = 1;
  EXPECT_FALSE(c.isValid(&why));
  EXPECT_NE(why.find("motion_blur/samples"), std::string::npos) << why;
}

}  // namespace
