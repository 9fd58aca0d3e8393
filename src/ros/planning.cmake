# ROS part of module `planning`: planner_node (ros/planner_server.h), modes circular and
# ours; it decodes octomap/binary through the volumetric node's message helpers.
add_library(active_mvs_ros_planning src/ros/planner_server.cpp
  src/ros/planner_server_baselines.cpp src/ros/surface_worker.cpp)
target_link_libraries(active_mvs_ros_planning PUBLIC active_mvs_ros active_mvs_planning
  active_mvs_ros_volumetric ${catkin_LIBRARIES})
add_dependencies(active_mvs_ros_planning ${PROJECT_NAME}_generate_messages_cpp)
add_executable(planner_node src/nodes/planner_node.cpp)
target_link_libraries(planner_node active_mvs_ros_planning)
install(TARGETS active_mvs_ros_planning planner_node
  ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

if(CATKIN_ENABLE_TESTING)
  # Registered with catkin directly (what add_rostest does): the top level finds rostest
  # only after the ROS fragments are included.
  catkin_run_tests_target("rostest" "test_integration_planner_node.test"
    "rostest-test_integration_planner_node.xml"
    COMMAND "${PYTHON_EXECUTABLE} /usr/bin/rostest --pkgdir=${PROJECT_SOURCE_DIR} --package=${PROJECT_NAME} --results-filename test_integration_planner_node.xml --results-base-dir \"${CATKIN_TEST_RESULTS_DIR}\" ${CMAKE_CURRENT_SOURCE_DIR}/test/integration/planner_node.test"
    DEPENDENCIES planner_node)
endif()

if(CATKIN_ENABLE_TESTING)
  # mode ours on the small scene, the whole pipeline in ground-truth depth mode
  catkin_run_tests_target("rostest" "test_integration_planner_ours.test"
    "rostest-test_integration_planner_ours.xml"
    COMMAND "${PYTHON_EXECUTABLE} /usr/bin/rostest --pkgdir=${PROJECT_SOURCE_DIR} --package=${PROJECT_NAME} --results-filename test_integration_planner_ours.xml --results-base-dir \"${CATKIN_TEST_RESULTS_DIR}\" ${CMAKE_CURRENT_SOURCE_DIR}/test/integration/planner_ours.test"
    DEPENDENCIES planner_node mav_simulator_node slam_node depth_node surfel_node volumetric_node
      scene_tool eval_model)
  # The baselines nbv and subcov (issue 12) on the small scene, the same pipeline.
  foreach(mode nbv subcov)
    catkin_run_tests_target("rostest" "test_integration_planner_${mode}.test"
      "rostest-test_integration_planner_${mode}.xml"
      COMMAND "${PYTHON_EXECUTABLE} /usr/bin/rostest --pkgdir=${PROJECT_SOURCE_DIR} --package=${PROJECT_NAME} --results-filename test_integration_planner_${mode}.xml --results-base-dir \"${CATKIN_TEST_RESULTS_DIR}\" ${CMAKE_CURRENT_SOURCE_DIR}/test/integration/planner_${mode}.test"
      DEPENDENCIES planner_node mav_simulator_node slam_node depth_node surfel_node volumetric_node
        scene_tool eval_model)
  endforeach()
  # Issue 15: ~80 malformed messages to the nodes of a running mission; all stay alive and go on.
  catkin_run_tests_target("rostest" "test_integration_hostile_input.test"
    "rostest-test_integration_hostile_input.xml"
    COMMAND "${PYTHON_EXECUTABLE} /usr/bin/rostest --pkgdir=${PROJECT_SOURCE_DIR} --package=${PROJECT_NAME} --results-filename test_integration_hostile_input.xml --results-base-dir \"${CATKIN_TEST_RESULTS_DIR}\" ${CMAKE_CURRENT_SOURCE_DIR}/test/integration/hostile_input.test"
    DEPENDENCIES planner_node mav_simulator_node slam_node depth_node surfel_node volumetric_node
      pipeline_monitor_node)
endif()
