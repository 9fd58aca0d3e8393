#include <stdexcept>

#include <ros/ros.h>

#include "active_mvs/ros/pipeline_monitor.h"

int main(int argc, char** argv) {
  ros::init(argc, argv, "pipeline_monitor");
  try {
    active_mvs::PipelineMonitorServer server(ros::NodeHandle(), ros::NodeHandle("~"));
    ros::spin();
  } catch (const std::invalid_argument&) {
    return 1;
  }
  return 0;
}
