# Module `slam`: keyframe selection. So far the ground-truth mode of slam_node (keyframes at
# a regular frame interval, covisibility by view overlap); the visual SLAM comes later. No ROS.
add_library(active_mvs_slam
  src/slam/ground_truth_keyframer.cpp
)
target_include_directories(active_mvs_slam PUBLIC include)
target_link_libraries(active_mvs_slam PUBLIC active_mvs_common)
install(TARGETS active_mvs_slam
  ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

if(CATKIN_ENABLE_TESTING)
  catkin_add_gtest(test_slam test/unit/slam/test_ground_truth_keyframer.cpp)
  target_link_libraries(test_slam active_mvs_slam gtest_main)
endif()
