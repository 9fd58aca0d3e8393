# ROS part of module `surfel`: surfel_node (ros/surfel_server.h) and its rostest.
add_library(active_mvs_ros_surfel src/ros/surfel_server.cpp)
target_link_libraries(active_mvs_ros_surfel PUBLIC active_mvs_ros active_mvs_surfel ${catkin_LIBRARIES})
add_dependencies(active_mvs_ros_surfel ${PROJECT_NAME}_generate_messages_cpp)
add_executable(surfel_node src/nodes/surfel_node.cpp)
target_link_libraries(surfel_node active_mvs_ros_surfel)
install(TARGETS active_mvs_ros_surfel surfel_node
  ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

if(CATKIN_ENABLE_TESTING)
  # Depth maps of a synthetic box in (some malformed), the surfel cloud, pose updates and the
  # save_model service checked. Registered with catkin directly (what add_rostest_gtest does):
  # the top level finds rostest only after the ROS fragments are included.
  catkin_add_executable_with_gtest(surfel_node_test test/integration/surfel_node_test.cpp)
  target_link_libraries(surfel_node_test active_mvs_ros active_mvs_surfel ${catkin_LIBRARIES} ${GTEST_LIBRARIES})
  add_dependencies(surfel_node_test surfel_node ${PROJECT_NAME}_generate_messages_cpp)
  catkin_run_tests_target("rostest" "test_integration_surfel_node.test"
    "rostest-test_integration_surfel_node.xml"
    COMMAND "${PYTHON_EXECUTABLE} /usr/bin/rostest --pkgdir=${PROJECT_SOURCE_DIR} --package=${PROJECT_NAME} --results-filename test_integration_surfel_node.xml --results-base-dir \"${CATKIN_TEST_RESULTS_DIR}\" ${CMAKE_CURRENT_SOURCE_DIR}/test/integration/surfel_node.test"
    DEPENDENCIES surfel_node surfel_node_test)
  # The same test binary against a node with publish_period_s and publish_min_weight set.
  catkin_run_tests_target("rostest" "test_integration_surfel_node_throttled.test"
    "rostest-test_integration_surfel_node_throttled.xml"
    COMMAND "${PYTHON_EXECUTABLE} /usr/bin/rostest --pkgdir=${PROJECT_SOURCE_DIR} --package=${PROJECT_NAME} --results-filename test_integration_surfel_node_throttled.xml --results-base-dir \"${CATKIN_TEST_RESULTS_DIR}\" ${CMAKE_CURRENT_SOURCE_DIR}/test/integration/surfel_node_throttled.test"
    DEPENDENCIES surfel_node surfel_node_test)
endif()
