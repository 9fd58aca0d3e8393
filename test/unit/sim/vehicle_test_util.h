// Shared by the vehicle unit tests: the project's hexacopter model.
#pragma once

#include <string>

#include <gtest/gtest.h>

#include "active_mvs/sim/vehicle_model.h"

namespace active_mvs {
namespace sim {

/// The hexacopter of urdf/hexacopter.urdf (AMVS_URDF_DIR is set by vehicle.cmake); a
/// failure to load fails the calling test.
inline VehicleModel loadTestVehicleModel() {
  VehicleModel m;
  std::string why;
  EXPECT_TRUE(
      loadVehicleModelFromUrdfFile(std::string(AMVS_URDF_DIR) + "/hexacopter.urdf", &m, &why))
      << why;
  return m;
}

}  // namespace sim
}  // namespace active_mvs
