#include <stdexcept>

#include <ros/ros.h>

#include "active_mvs/ros/planner_server.h"

int main(int argc, char** argv) {
  ros::init(argc, argv, "planner_node");
  try {
    active_mvs::PlannerServer server(ros::NodeHandle(), ros::NodeHandle("~"));
    ros::spin();
  } catch (const std::invalid_argument&) {
    return 1;
  }
  return 0;
}
