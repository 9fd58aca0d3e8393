#include <stdexcept>

#include <ros/ros.h>

#include "active_mvs/ros/mav_simulator.h"

int main(int argc, char** argv) {
  ros::init(argc, argv, "mav_simulator");
  try {
    active_mvs::MavSimulatorServer server(ros::NodeHandle(), ros::NodeHandle("~"));
    server.run();
  } catch (const std::invalid_argument&) {
    return 1;
  }
  return 0;
}
