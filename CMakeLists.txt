cmake_minimum_required(VERSION 3.16)
project(active_mvs)

if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
add_compile_options(-Wall -Wextra)

find_package(catkin REQUIRED COMPONENTS
  roscpp
  rospy
  std_msgs
  std_srvs
  geometry_msgs
  sensor_msgs
  nav_msgs
  trajectory_msgs
  visualization_msgs
  rosgraph_msgs
  tf2
  tf2_ros
  tf2_geometry_msgs
  image_transport
  cv_bridge
  pcl_conversions
  rosbag
  message_generation
)
find_package(Eigen3 REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)

add_message_files(FILES
  Keyframe.msg
  KeyframePoses.msg
  DepthMap.msg
  ViewTarget.msg
  ViewTargets.msg
  Octomap.msg
  MissionStatus.msg
  PlannerAck.msg
)
add_service_files(FILES SaveModel.srv)
generate_messages(DEPENDENCIES std_msgs geometry_msgs sensor_msgs)

if(CATKIN_ENABLE_TESTING)
  # Before the fragments, so that they can use add_rostest and friends.
  find_package(rostest REQUIRED)
  find_package(roslaunch REQUIRED)
endif()

# Include directories of the external libraries every module uses (system, so their
# warnings stay out of ours).
include_directories(SYSTEM ${EIGEN3_INCLUDE_DIRS} ${OpenCV_INCLUDE_DIRS} ${catkin_INCLUDE_DIRS})

# Only the libraries of the foundation are exported; the module libraries are for the
# nodes of this package (no other package links them).
catkin_package(
  INCLUDE_DIRS include
  LIBRARIES active_mvs_common active_mvs_ros
  CATKIN_DEPENDS message_runtime roscpp std_msgs std_srvs geometry_msgs sensor_msgs nav_msgs
                 trajectory_msgs visualization_msgs rosgraph_msgs
  DEPENDS EIGEN3 OpenCV
)

# The module dependency rule (docs/architecture.md): no ROS in a core module, no
# module using one that comes after it. Checked at configure time and on every build.
execute_process(
  COMMAND ${PYTHON_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/scripts/check_layering.py
          ${CMAKE_CURRENT_SOURCE_DIR}
  RESULT_VARIABLE amvs_layering_result)
if(NOT amvs_layering_result EQUAL 0)
  message(FATAL_ERROR "The module dependency rule is broken (see the lines above).")
endif()
add_custom_target(active_mvs_check_layering ALL
  COMMAND ${PYTHON_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/scripts/check_layering.py
          ${CMAKE_CURRENT_SOURCE_DIR}
  COMMENT "Checking the module dependency rule")

# Core modules, in dependency order. Each src/<module>/module.cmake defines the library
# active_mvs_<module>, its tests, benchmarks and tools, and installs its targets; a module
# that has not been started yet has no fragment.
include(src/common/module.cmake)
include(src/sim/module.cmake OPTIONAL)
include(src/slam/module.cmake OPTIONAL)
include(src/depth/module.cmake OPTIONAL)
include(src/surfel/module.cmake OPTIONAL)
include(src/volumetric/module.cmake OPTIONAL)
include(src/eval/module.cmake OPTIONAL)
include(src/planning/module.cmake OPTIONAL)

# The ROS layer: conversions and the node servers.
# The message formats (conversions, cloud_conversions, trajectory_conversions) use the plain
# data types of the core modules (Surfel, ViewPose, Waypoint), never their functions: the
# library links only active_mvs_common.
add_library(active_mvs_ros
  src/ros/checkpoint.cpp
  src/ros/conversions.cpp
  src/ros/image_conversions.cpp
  src/ros/cloud_conversions.cpp
  src/ros/trajectory_conversions.cpp
  src/ros/pipeline_monitor.cpp
)
target_include_directories(active_mvs_ros PUBLIC include)
target_link_libraries(active_mvs_ros PUBLIC active_mvs_common ${catkin_LIBRARIES})
add_dependencies(active_mvs_ros ${PROJECT_NAME}_generate_messages_cpp)

add_executable(pipeline_monitor_node src/nodes/pipeline_monitor_node.cpp)
target_link_libraries(pipeline_monitor_node active_mvs_ros)

# Nodes and ROS-layer parts contributed by the modules (src/ros/<module>.cmake).
include(src/ros/sim.cmake OPTIONAL)
include(src/ros/slam.cmake OPTIONAL)
include(src/ros/depth.cmake OPTIONAL)
include(src/ros/surfel.cmake OPTIONAL)
include(src/ros/volumetric.cmake OPTIONAL)
include(src/ros/eval.cmake OPTIONAL)
include(src/ros/planning.cmake OPTIONAL)

# Benchmarks: figures, not pass/fail (scripts/bench NAME runs bench_NAME).
add_executable(bench_camera_projection bench/camera_projection.cpp)
target_link_libraries(bench_camera_projection active_mvs_common)

install(TARGETS active_mvs_ros pipeline_monitor_node bench_camera_projection
  ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
install(DIRECTORY include/${PROJECT_NAME}/ DESTINATION ${CATKIN_PACKAGE_INCLUDE_DESTINATION})
install(DIRECTORY launch config rviz scenes DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})
install(PROGRAMS scripts/setup_deps scripts/build scripts/test scripts/lint scripts/bench
                 scripts/run_mission scripts/mission scripts/experiment scripts/screenshot
                 scripts/replay
        DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
catkin_install_python(PROGRAMS scripts/check_layering.py scripts/bag_player.py
                      DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

if(CATKIN_ENABLE_TESTING)
  # Every launch file parses and names existing packages and nodes.
  roslaunch_add_file_check(launch)
  catkin_add_gtest(test_ros_conversions test/unit/ros/test_conversions.cpp
                   test/unit/ros/test_image_conversions.cpp
                   test/unit/ros/test_cloud_conversions.cpp
                   test/unit/ros/test_trajectory_conversions.cpp
                   test/unit/ros/test_log_throttle.cpp)
  target_link_libraries(test_ros_conversions active_mvs_ros gtest_main gtest)

  # Python unit test of the layering check itself (it must be able to fail).
  catkin_run_tests_target("pyunit" "check_layering" "rosunit-check_layering.xml"
    COMMAND "${PYTHON_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/test/unit/test_check_layering.py --gtest_output=xml:${CATKIN_TEST_RESULTS_DIR}/${PROJECT_NAME}/rosunit-check_layering.xml"
    WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
  # Python unit test of the mission supervisor's pieces (end conditions, exit codes, the
  # Poisson fallback, metrics.json), with fake tools and no ROS graph.
  catkin_run_tests_target("pyunit" "mission_supervisor" "rosunit-mission_supervisor.xml"
    COMMAND "${PYTHON_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/test/unit/test_mission_supervisor.py --gtest_output=xml:${CATKIN_TEST_RESULTS_DIR}/${PROJECT_NAME}/rosunit-mission_supervisor.xml"
    WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})

  # Python unit test of scripts/experiment (mission list, resumability, Table I, the -j pool
  # with a stand-in mission command), no ROS graph.
  catkin_run_tests_target("pyunit" "experiment" "rosunit-experiment.xml"
    COMMAND "${PYTHON_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/test/unit/test_experiment.py --gtest_output=xml:${CATKIN_TEST_RESULTS_DIR}/${PROJECT_NAME}/rosunit-experiment.xml"
    WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})

  # Python unit test of scripts/screenshot's pieces (view configs, camera fit, content test,
  # Xvfb's failures), no ROS and no display.
  catkin_run_tests_target("pyunit" "screenshot" "rosunit-screenshot.xml"
    COMMAND "${PYTHON_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/test/unit/test_screenshot.py --gtest_output=xml:${CATKIN_TEST_RESULTS_DIR}/${PROJECT_NAME}/rosunit-screenshot.xml"
    WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
  # scripts/screenshot with real rviz under Xvfb on published data: the PNGs are not blank.
  add_rostest(test/integration/screenshot.test)

  # Python unit test of the replay's bag checks (missing, truncated, foreign bags; topics,
  # types, message definitions, cameras) and the replay supervisor's pieces, no roscore.
  catkin_run_tests_target("pyunit" "replay_bag" "rosunit-replay_bag.xml"
    COMMAND "${PYTHON_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/test/unit/test_replay_bag.py --gtest_output=xml:${CATKIN_TEST_RESULTS_DIR}/${PROJECT_NAME}/rosunit-replay_bag.xml"
    WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})

  # Integration: the message contract in C++ and in Python.
  add_rostest_gtest(pipeline_monitor_test test/integration/pipeline_monitor.test
                    test/integration/pipeline_monitor_test.cpp)
  target_link_libraries(pipeline_monitor_test active_mvs_ros)
  add_dependencies(pipeline_monitor_test pipeline_monitor_node)
  add_rostest(test/integration/pipeline_monitor_py.test DEPENDENCIES pipeline_monitor_node)
  # End to end: scripts/mission on the small scene (188x120, true depth) through the
  # supervisor, flown to the end and stopped by SIGINT in the air; the results checked.
  catkin_run_tests_target("pyunit" "mission" "rosunit-mission.xml"
    COMMAND "${PYTHON_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/test/integration/mission_test.py --gtest_output=xml:${CATKIN_TEST_RESULTS_DIR}/${PROJECT_NAME}/rosunit-mission.xml"
    WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
  # The small mission twice, once beside a CPU hog: the same keyframes and the same surfel
  # model (lockstep with the pipeline and the planner, docs/simulator.md); about 2 minutes.
  catkin_run_tests_target("pyunit" "determinism" "rosunit-determinism.xml"
    COMMAND "${PYTHON_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/test/integration/determinism_test.py --gtest_output=xml:${CATKIN_TEST_RESULTS_DIR}/${PROJECT_NAME}/rosunit-determinism.xml"
    WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
  # kill -9 of planner_node, depth_node, surfel_node and volumetric_node in a small mission:
  # respawned, checkpoints restored, the mission ends with its model (issue 15); ~3 minutes.
  catkin_run_tests_target("pyunit" "fault" "rosunit-fault.xml"
    COMMAND "${PYTHON_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/test/integration/fault_test.py --gtest_output=xml:${CATKIN_TEST_RESULTS_DIR}/${PROJECT_NAME}/rosunit-fault.xml"
    WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
  # Failure paths: each node's invalid-parameter exit, the exit codes of the eval tools.
  add_rostest(test/integration/node_failures.test
              DEPENDENCIES slam_node depth_node surfel_node volumetric_node planner_node
                           pipeline_monitor_node poisson_mesh eval_model)
  # planner_node's failed state in both modes (a box too small for the rings, a map that
  # stays empty).
  add_rostest(test/integration/planner_failed.test DEPENDENCIES planner_node volumetric_node)
  # depth_node in ground-truth mode: depth maps, depth/skipped and depth/ack per keyframe.
  add_rostest(test/integration/depth_ground_truth.test DEPENDENCIES depth_node)
  # Replay of the committed short bag (test/data/replay_small.bag) through replay.launch: every
  # keyframe played and acknowledged, the surfels on the target.
  add_rostest(test/integration/replay.test DEPENDENCIES depth_node surfel_node volumetric_node
                                                       scene_tool)
  # scripts/replay end to end on the same bag (metrics.json, the model files) and its exit
  # status 2 on a missing, truncated and foreign bag.
  catkin_run_tests_target("pyunit" "replay_script" "rosunit-replay_script.xml"
    COMMAND "${PYTHON_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/test/integration/replay_script_test.py --gtest_output=xml:${CATKIN_TEST_RESULTS_DIR}/${PROJECT_NAME}/rosunit-replay_script.xml"
    WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
endif()
