# Module `slam`: keyframes and camera poses for slam_node. The ground-truth mode (keyframes
# at a regular frame interval, covisibility by view overlap), the ground truth with drift and
# noise, and the stereo visual SLAM (ORB features, PnP tracking, local bundle adjustment,
# loop closure with a pose graph; issue 14). No ROS. OpenCV's features2d and calib3d and
# Ceres stay inside the .cpp files (Ceres also in reprojection_error.h, included only by the
# slam sources and tests).
find_package(Ceres REQUIRED)
foreach(m opencv_features2d opencv_calib3d)
  if(NOT TARGET ${m})
    message(FATAL_ERROR "module slam needs ${m} (Debian: libopencv-dev)")
  endif()
endforeach()
add_library(active_mvs_slam
  src/slam/ground_truth_keyframer.cpp
  src/slam/slam_mode.cpp
  src/slam/noisy_pose_model.cpp
  src/slam/stereo_features.cpp
  src/slam/pose_estimation.cpp
  src/slam/bundle_adjustment.cpp
  src/slam/pose_graph.cpp
  src/slam/stereo_slam.cpp
)
target_include_directories(active_mvs_slam PUBLIC include)
target_link_libraries(active_mvs_slam PUBLIC active_mvs_common Ceres::ceres
  PRIVATE opencv_features2d opencv_calib3d)
install(TARGETS active_mvs_slam
  ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

# Benchmark: the visual SLAM along a rendered flight (scripts/bench slam): the Circular
# planner's path (module planning, defined later; CMake resolves the target at generation).
add_executable(bench_slam bench/slam.cpp)
target_link_libraries(bench_slam active_mvs_slam active_mvs_sim active_mvs_planning)
target_compile_definitions(bench_slam PRIVATE AMVS_SCENES_DIR="${CMAKE_CURRENT_SOURCE_DIR}/scenes")
install(TARGETS bench_slam RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

if(CATKIN_ENABLE_TESTING)
  catkin_add_gtest(test_slam
    test/unit/slam/test_ground_truth_keyframer.cpp
    test/unit/slam/test_noisy_pose_model.cpp
    test/unit/slam/test_stereo_features.cpp
    test/unit/slam/test_pose_estimation.cpp
    test/unit/slam/test_bundle_adjustment.cpp
    test/unit/slam/test_pose_graph.cpp
    test/unit/slam/test_stereo_slam.cpp
  )
  target_link_libraries(test_slam active_mvs_slam active_mvs_sim gtest_main)
  target_compile_definitions(test_slam PRIVATE AMVS_SCENES_DIR="${CMAKE_CURRENT_SOURCE_DIR}/scenes")
endif()
