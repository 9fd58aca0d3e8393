# Module `surfel`: the surface model F of PAPER.md section IV.C-D (surfel initialisation and
# fusion from depth maps, removal of inactive low-weight surfels, keyframe-anchored pose
# updates, PLY export). No ROS; uses common only.
# Threads::Threads: found by the common fragment (catkin_lint rejects a second find_package).
add_library(active_mvs_surfel
  src/surfel/surfel_map.cpp
  src/surfel/ply_io.cpp
  src/surfel/surfel_checkpoint.cpp
  src/surfel/synthetic_frames.cpp
)
target_include_directories(active_mvs_surfel PUBLIC include)
target_link_libraries(active_mvs_surfel PUBLIC active_mvs_common ${OpenCV_LIBS} Threads::Threads)
target_compile_options(active_mvs_surfel PRIVATE -O3 -fno-math-errno)
install(TARGETS active_mvs_surfel
  ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

if(CATKIN_ENABLE_TESTING)
  catkin_add_gtest(test_surfel
    test/unit/surfel/test_surfel_map.cpp
    test/unit/surfel/test_ply_io.cpp
  )
  target_link_libraries(test_surfel active_mvs_surfel gtest_main gtest)
endif()

# Benchmark (scripts/bench surfel): fusion of synthetic depth maps of a wall into a ~1M
# surfel map.
add_executable(bench_surfel bench/surfel.cpp)
# (--remode feeds it REMODE depth maps from module depth, which comes before surfel.)
target_link_libraries(bench_surfel active_mvs_surfel active_mvs_depth)
install(TARGETS bench_surfel RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
