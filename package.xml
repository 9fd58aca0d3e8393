<?xml version="1.0"?>
<package format="2">
  <name>active_mvs</name>
  <version>0.1.0</version>
  <description>
    Active 3D modeling via online multi-view stereo (Song, Kim and Jo, ICRA 2020):
    a simulated MAV reconstructs a structure online (REMODE depth, surfels, OctoMap) and
    plans its path from the quality of the model.
  </description>
  <maintainer email="dev@active-mvs.invalid">active_mvs developers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>catkin</buildtool_depend>

  <build_depend>message_generation</build_depend>
  <build_export_depend>message_runtime</build_export_depend>
  <exec_depend>message_runtime</exec_depend>

  <depend>roscpp</depend>
  <depend>rospy</depend>
  <depend>std_msgs</depend>
  <depend>std_srvs</depend>
  <depend>geometry_msgs</depend>
  <depend>sensor_msgs</depend>
  <depend>nav_msgs</depend>
  <depend>trajectory_msgs</depend>
  <depend>visualization_msgs</depend>
  <depend>rosgraph_msgs</depend>
  <depend>tf2</depend>
  <depend>tf2_ros</depend>
  <depend>tf2_geometry_msgs</depend>
  <depend>image_transport</depend>
  <depend>cv_bridge</depend>
  <depend>pcl_conversions</depend>
  <depend>rosbag</depend>

  <depend>eigen</depend>
  <depend>libopencv-dev</depend>
  <depend>libpcl-all-dev</depend>
  <depend>octomap</depend>
  <depend>ceres-solver</depend>
  <depend>ompl</depend>
  <depend>urdfdom</depend>
  <depend>bullet</depend>
  <depend>assimp</depend>
  <depend>tinyxml2</depend>
  <depend>yaml-cpp</depend>
  <depend>libosmesa6-dev</depend>

  <exec_depend>roslaunch</exec_depend>
  <exec_depend>rviz</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-pil</exec_depend>

  <test_depend>rostest</test_depend>
  <test_depend>roslaunch</test_depend>
  <test_depend>rosunit</test_depend>
  <test_depend>gtest</test_depend>
</package>
