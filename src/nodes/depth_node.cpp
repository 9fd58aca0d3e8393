#include <stdexcept>

#include <ros/ros.h>

#include "active_mvs/ros/depth_server.h"

int main(int argc, char** argv) {
  // The server handles SIGINT: it publishes the pending depth maps before shutting down.
  ros::init(argc, argv, "depth_node", ros::init_options::NoSigintHandler);
  try {
    active_mvs::DepthServer server(ros::NodeHandle(), ros::NodeHandle("~"));
    server.flushOnShutdownSignal();
    ros::spin();
  } catch (const std::invalid_argument&) {
    return 1;
  }
  return 0;
}
