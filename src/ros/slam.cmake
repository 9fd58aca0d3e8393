# ROS part of module `slam`: slam_node (ros/slam_server.h): ground_truth, noisy_ground_truth
# and visual modes.
add_library(active_mvs_ros_slam src/ros/slam_server.cpp)
target_link_libraries(active_mvs_ros_slam PUBLIC active_mvs_ros active_mvs_slam ${catkin_LIBRARIES})
add_dependencies(active_mvs_ros_slam ${PROJECT_NAME}_generate_messages_cpp)
add_executable(slam_node src/nodes/slam_node.cpp)
target_link_libraries(slam_node active_mvs_ros_slam)
install(TARGETS active_mvs_ros_slam slam_node
  ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

if(CATKIN_ENABLE_TESTING)
  # Images, camera_info, odometry and the camera mount tf in; keyframes at the interval out.
  # Registered with catkin directly (what add_rostest_gtest does): the top level finds
  # rostest only after the ROS fragments are included.
  catkin_add_executable_with_gtest(slam_node_test test/integration/slam_node_test.cpp)
  target_link_libraries(slam_node_test active_mvs_ros ${catkin_LIBRARIES} ${GTEST_LIBRARIES})
  add_dependencies(slam_node_test slam_node ${PROJECT_NAME}_generate_messages_cpp)
  catkin_run_tests_target("rostest" "test_integration_slam_node.test"
    "rostest-test_integration_slam_node.xml"
    COMMAND "${PYTHON_EXECUTABLE} /usr/bin/rostest --pkgdir=${PROJECT_SOURCE_DIR} --package=${PROJECT_NAME} --results-filename test_integration_slam_node.xml --results-base-dir \"${CATKIN_TEST_RESULTS_DIR}\" ${CMAKE_CURRENT_SOURCE_DIR}/test/integration/slam_node.test"
    DEPENDENCIES slam_node slam_node_test)
  # Visual mode: stereo pairs of the small scene rendered by the test node (sim core).
  catkin_add_executable_with_gtest(slam_visual_test test/integration/slam_visual_test.cpp)
  target_link_libraries(slam_visual_test active_mvs_ros active_mvs_sim ${catkin_LIBRARIES}
    ${GTEST_LIBRARIES})
  target_compile_definitions(slam_visual_test PRIVATE
    AMVS_SCENES_DIR="${CMAKE_CURRENT_SOURCE_DIR}/scenes")
  add_dependencies(slam_visual_test slam_node ${PROJECT_NAME}_generate_messages_cpp)
  catkin_run_tests_target("rostest" "test_integration_slam_visual.test"
    "rostest-test_integration_slam_visual.xml"
    COMMAND "${PYTHON_EXECUTABLE} /usr/bin/rostest --pkgdir=${PROJECT_SOURCE_DIR} --package=${PROJECT_NAME} --results-filename test_integration_slam_visual.xml --results-base-dir \"${CATKIN_TEST_RESULTS_DIR}\" ${CMAKE_CURRENT_SOURCE_DIR}/test/integration/slam_visual.test"
    DEPENDENCIES slam_node slam_visual_test)
endif()
