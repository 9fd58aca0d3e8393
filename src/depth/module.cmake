# Module `depth`: REMODE online multi-view stereo (depth filter, TV regularisation), the
# paper's post-processing (section IV.B) and source selection (section V.E). No ROS.
# OpenCV contrib's ximgproc (libopencv-contrib-dev) for fastGlobalSmootherFilter. The top level
# already found OpenCV (core imgproc imgcodecs); its config defines every installed module's
# imported target, so link opencv_ximgproc directly (a second find_package(OpenCV) with other
# components would shadow the first).
if(NOT TARGET opencv_ximgproc)
  message(FATAL_ERROR "module depth needs OpenCV ximgproc (Debian: libopencv-contrib-dev)")
endif()
add_library(active_mvs_depth
  src/depth/depth_filter.cpp
  src/depth/synthetic_views.cpp
  src/depth/tv_regularizer.cpp
  src/depth/post_processing.cpp
  src/depth/depth_estimator.cpp
  src/depth/ground_truth_depth.cpp
)
target_include_directories(active_mvs_depth PUBLIC include)
target_link_libraries(active_mvs_depth PUBLIC active_mvs_common ${OpenCV_LIBS} Threads::Threads
  PRIVATE opencv_ximgproc)
install(TARGETS active_mvs_depth
  ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
# -fno-trapping-math: no code here traps on floating-point exceptions; lets GCC turn the
# TV projection's select into vector code (same IEEE results, no reassociation).
target_compile_options(active_mvs_depth PRIVATE -O3 -fno-math-errno -fno-trapping-math)

if(CATKIN_ENABLE_TESTING)
  catkin_add_gtest(test_depth
    test/unit/depth/test_depth_filter.cpp
    test/unit/depth/test_tv_post.cpp
    test/unit/depth/test_depth_estimator.cpp
    test/unit/depth/test_ground_truth_depth.cpp
  )
  target_link_libraries(test_depth active_mvs_depth gtest_main gtest)
endif()

# Benchmark (scripts/bench depth): on the simulator's church / capitol renders when the
# sim module has its renderer, else on analytic synthetic renders.
add_executable(bench_depth bench/depth.cpp)
string(FIND "${AMVS_SIM_SOURCES}" "renderer.cpp" amvs_depth_sim_renderer)
if(amvs_depth_sim_renderer GREATER -1)
  target_link_libraries(bench_depth active_mvs_depth active_mvs_sim)
  target_compile_definitions(bench_depth PRIVATE AMVS_HAVE_SIM_RENDERER)
else()
  target_link_libraries(bench_depth active_mvs_depth)
endif()
install(TARGETS bench_depth RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
