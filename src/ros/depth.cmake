# ROS part of module `depth`: depth_node (ros/depth_server.h) and its rostest.
add_library(active_mvs_ros_depth src/ros/depth_server.cpp)
target_link_libraries(active_mvs_ros_depth PUBLIC active_mvs_ros active_mvs_depth ${catkin_LIBRARIES})
add_dependencies(active_mvs_ros_depth ${PROJECT_NAME}_generate_messages_cpp)
add_executable(depth_node src/nodes/depth_node.cpp)
target_link_libraries(depth_node active_mvs_ros_depth)
install(TARGETS active_mvs_ros_depth depth_node
  ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

if(CATKIN_ENABLE_TESTING)
  # Keyframes of a synthetic textured block in, depth maps checked against the true depth.
  # Registered with catkin directly (what add_rostest_gtest does): the top level finds
  # rostest only after the ROS fragments are included.
  catkin_add_executable_with_gtest(depth_node_test test/integration/depth_node_test.cpp)
  target_link_libraries(depth_node_test active_mvs_ros active_mvs_depth ${catkin_LIBRARIES} ${GTEST_LIBRARIES})
  add_dependencies(depth_node_test depth_node ${PROJECT_NAME}_generate_messages_cpp)
  catkin_run_tests_target("rostest" "test_integration_depth_node.test"
    "rostest-test_integration_depth_node.xml"
    COMMAND "${PYTHON_EXECUTABLE} /usr/bin/rostest --pkgdir=${PROJECT_SOURCE_DIR} --package=${PROJECT_NAME} --results-filename test_integration_depth_node.xml --results-base-dir \"${CATKIN_TEST_RESULTS_DIR}\" ${CMAKE_CURRENT_SOURCE_DIR}/test/integration/depth_node.test"
    DEPENDENCIES depth_node depth_node_test)

  # Recorded keyframes (a bag of the simulator's small scene) in, depth maps checked against
  # the scene's true depth rendered by the sim module.
  catkin_add_executable_with_gtest(depth_replay_test test/integration/depth_replay_test.cpp)
  target_link_libraries(depth_replay_test active_mvs_ros active_mvs_sim ${catkin_LIBRARIES}
    ${GTEST_LIBRARIES})
  add_dependencies(depth_replay_test depth_node ${PROJECT_NAME}_generate_messages_cpp)
  catkin_run_tests_target("rostest" "test_integration_depth_replay.test"
    "rostest-test_integration_depth_replay.xml"
    COMMAND "${PYTHON_EXECUTABLE} /usr/bin/rostest --pkgdir=${PROJECT_SOURCE_DIR} --package=${PROJECT_NAME} --results-filename test_integration_depth_replay.xml --results-base-dir \"${CATKIN_TEST_RESULTS_DIR}\" ${CMAKE_CURRENT_SOURCE_DIR}/test/integration/depth_replay.test"
    DEPENDENCIES depth_node depth_replay_test)
endif()
