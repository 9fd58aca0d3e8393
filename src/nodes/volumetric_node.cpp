#include <stdexcept>

#include <ros/ros.h>

#include "active_mvs/ros/volumetric_server.h"

int main(int argc, char** argv) {
  ros::init(argc, argv, "volumetric_node");
  try {
    active_mvs::VolumetricServer server(ros::NodeHandle(), ros::NodeHandle("~"));
    ros::spin();
  } catch (const std::invalid_argument&) {
    return 1;
  }
  return 0;
}
