# ROS part of module `sim`: the mav_simulator node (ros/mav_simulator.h), its rostest, and
# the dynamics benchmark (declared here because scripts/bench lists the benchmarks of
# src/<module>/module.cmake and src/ros/*.cmake only; it links no ROS).
add_executable(bench_dynamics bench/dynamics.cpp)
target_link_libraries(bench_dynamics active_mvs_sim)
target_compile_definitions(bench_dynamics PRIVATE AMVS_URDF_DIR="${CMAKE_CURRENT_SOURCE_DIR}/urdf")

# The simulator node: its server library and the 15-line main.
add_library(active_mvs_ros_sim src/ros/mav_simulator.cpp)
target_link_libraries(active_mvs_ros_sim PUBLIC active_mvs_ros active_mvs_sim ${catkin_LIBRARIES})
add_dependencies(active_mvs_ros_sim ${PROJECT_NAME}_generate_messages_cpp)
add_executable(mav_simulator_node src/nodes/mav_simulator_node.cpp)
target_link_libraries(mav_simulator_node active_mvs_ros_sim)
install(TARGETS active_mvs_ros_sim mav_simulator_node bench_dynamics
  ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

if(CATKIN_ENABLE_TESTING)
  # The node's Config checks (no roscore); the trajectory format is tested with ros_conv.
  catkin_add_gtest(test_ros_mav_simulator test/unit/ros/test_mav_simulator.cpp)
  target_link_libraries(test_ros_mav_simulator active_mvs_ros_sim gtest_main gtest)
  # The node's contract on the small scene: images, camera_info, odometry, arrival, bad input.
  # Registered with catkin directly (what add_rostest does): the top level finds rostest
  # only after the ROS fragments are included.
  catkin_run_tests_target("rostest" "test_integration_simulator.test"
    "rostest-test_integration_simulator.xml"
    COMMAND "${PYTHON_EXECUTABLE} /usr/bin/rostest --pkgdir=${PROJECT_SOURCE_DIR} --package=${PROJECT_NAME} --results-filename test_integration_simulator.xml --results-base-dir \"${CATKIN_TEST_RESULTS_DIR}\" ${CMAKE_CURRENT_SOURCE_DIR}/test/integration/simulator.test"
    DEPENDENCIES mav_simulator_node)
  # Two lockstep runs with the same command and seed: bit-identical odometry.
  catkin_run_tests_target("rostest" "test_integration_simulator_determinism.test"
    "rostest-test_integration_simulator_determinism.xml"
    COMMAND "${PYTHON_EXECUTABLE} /usr/bin/rostest --pkgdir=${PROJECT_SOURCE_DIR} --package=${PROJECT_NAME} --results-filename test_integration_simulator_determinism.xml --results-base-dir \"${CATKIN_TEST_RESULTS_DIR}\" ${CMAKE_CURRENT_SOURCE_DIR}/test/integration/simulator_determinism.test"
    DEPENDENCIES mav_simulator_node)
  # lockstep/timeout_s: the gate overridden after the timeout, once per pause.
  catkin_run_tests_target("rostest" "test_integration_simulator_lockstep.test"
    "rostest-test_integration_simulator_lockstep.xml"
    COMMAND "${PYTHON_EXECUTABLE} /usr/bin/rostest --pkgdir=${PROJECT_SOURCE_DIR} --package=${PROJECT_NAME} --results-filename test_integration_simulator_lockstep.xml --results-base-dir \"${CATKIN_TEST_RESULTS_DIR}\" ${CMAKE_CURRENT_SOURCE_DIR}/test/integration/simulator_lockstep.test"
    DEPENDENCIES mav_simulator_node)
  # lockstep/hold_after_done_s: the planner's done stops sim time after the hold.
  catkin_run_tests_target("rostest" "test_integration_simulator_hold.test"
    "rostest-test_integration_simulator_hold.xml"
    COMMAND "${PYTHON_EXECUTABLE} /usr/bin/rostest --pkgdir=${PROJECT_SOURCE_DIR} --package=${PROJECT_NAME} --results-filename test_integration_simulator_hold.xml --results-base-dir \"${CATKIN_TEST_RESULTS_DIR}\" ${CMAKE_CURRENT_SOURCE_DIR}/test/integration/simulator_hold.test"
    DEPENDENCIES mav_simulator_node)
endif()
