# ROS part of module `volumetric`: volumetric_node (ros/volumetric_server.h) and its rostest.
add_library(active_mvs_ros_volumetric src/ros/volumetric_server.cpp)
target_link_libraries(active_mvs_ros_volumetric PUBLIC active_mvs_ros active_mvs_volumetric
  ${catkin_LIBRARIES})
add_dependencies(active_mvs_ros_volumetric ${PROJECT_NAME}_generate_messages_cpp)
add_executable(volumetric_node src/nodes/volumetric_node.cpp)
target_link_libraries(volumetric_node active_mvs_ros_volumetric)
install(TARGETS active_mvs_ros_volumetric volumetric_node
  ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

if(CATKIN_ENABLE_TESTING)
  # Depth maps of a known wall in, octomap/binary read back with OctoMap and checked; frontier
  # markers; malformed depth maps, poses and surfels; a loop-closure re-initialisation.
  # Registered with catkin directly (what add_rostest_gtest does), as the other fragments do.
  catkin_add_executable_with_gtest(volumetric_node_test test/integration/volumetric_node_test.cpp)
  target_include_directories(volumetric_node_test SYSTEM PRIVATE ${OCTOMAP_INCLUDE_DIRS})
  target_link_libraries(volumetric_node_test active_mvs_ros_volumetric ${OCTOMAP_LIBRARIES}
    ${catkin_LIBRARIES} ${GTEST_LIBRARIES})
  add_dependencies(volumetric_node_test volumetric_node ${PROJECT_NAME}_generate_messages_cpp)
  catkin_run_tests_target("rostest" "test_integration_volumetric_node.test"
    "rostest-test_integration_volumetric_node.xml"
    COMMAND "${PYTHON_EXECUTABLE} /usr/bin/rostest --pkgdir=${PROJECT_SOURCE_DIR} --package=${PROJECT_NAME} --results-filename test_integration_volumetric_node.xml --results-base-dir \"${CATKIN_TEST_RESULTS_DIR}\" ${CMAKE_CURRENT_SOURCE_DIR}/test/integration/volumetric_node.test"
    DEPENDENCIES volumetric_node volumetric_node_test)
endif()
