# Module `common`: camera model, SE3 helpers, image utilities (and later the MVS
# stereo-pair heuristics shared by depth and planning). No ROS.
# Threads for common/parallel_for.h (the one parallel-for of the modules).
find_package(Threads REQUIRED)
add_library(active_mvs_common
  src/common/pinhole_camera.cpp
  src/common/se3.cpp
  src/common/image.cpp
  src/common/mvs_heuristics.cpp
  src/common/ply.cpp
  src/common/atomic_file.cpp
)
target_include_directories(active_mvs_common PUBLIC include)
target_link_libraries(active_mvs_common PUBLIC ${OpenCV_LIBS} Threads::Threads)
install(TARGETS active_mvs_common
  ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

if(CATKIN_ENABLE_TESTING)
  catkin_add_gtest(test_common
    test/unit/common/test_pinhole_camera.cpp
    test/unit/common/test_se3.cpp
    test/unit/common/test_image.cpp
    test/unit/common/test_mvs_heuristics.cpp
    test/unit/common/test_ply.cpp
    test/unit/common/test_parallel_for.cpp
    test/unit/common/test_validation.cpp
    test/unit/common/test_atomic_file.cpp
  )
  target_link_libraries(test_common active_mvs_common gtest_main gtest)
endif()
