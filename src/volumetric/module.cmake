# Module `volumetric`: the OctoMap volumetric map M (PAPER.md sections IV.D, V.A), built
# from depth maps, with frontiers and their clusters for the global planner. No ROS.
# OctoMap (Debian liboctomap-dev) stays private: its headers are only in the sources.
find_package(octomap REQUIRED)
add_library(active_mvs_volumetric
  src/volumetric/volumetric_map.cpp
)
target_include_directories(active_mvs_volumetric PUBLIC include)
target_include_directories(active_mvs_volumetric SYSTEM PRIVATE ${OCTOMAP_INCLUDE_DIRS})
target_link_libraries(active_mvs_volumetric PUBLIC active_mvs_common ${OpenCV_LIBS}
  PRIVATE ${OCTOMAP_LIBRARIES})
target_compile_options(active_mvs_volumetric PRIVATE -O3 -fno-math-errno)
install(TARGETS active_mvs_volumetric
  ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

if(CATKIN_ENABLE_TESTING)
  catkin_add_gtest(test_volumetric test/unit/volumetric/test_volumetric_map.cpp
    test/unit/volumetric/test_box_grid.cpp)
  # The tests read the serialised octree back with OctoMap itself.
  target_include_directories(test_volumetric SYSTEM PRIVATE ${OCTOMAP_INCLUDE_DIRS})
  target_link_libraries(test_volumetric active_mvs_volumetric ${OCTOMAP_LIBRARIES}
    gtest_main gtest)
endif()

# Benchmark (scripts/bench volumetric): integration and frontier update of a sequence of
# 752 x 480 analytic depth maps.
add_executable(bench_volumetric bench/volumetric.cpp)
target_include_directories(bench_volumetric SYSTEM PRIVATE ${OCTOMAP_INCLUDE_DIRS})
target_link_libraries(bench_volumetric active_mvs_volumetric ${OCTOMAP_LIBRARIES})
install(TARGETS bench_volumetric RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

# Tool: map_slices MAP.bt OUT.png --min X,Y,Z --max X,Y,Z --z Z1,... [--trajectory CSV]:
# horizontal slices of a saved map (free, occupied, unknown) with the flown path.
add_executable(map_slices src/volumetric/map_slices_main.cpp)
target_include_directories(map_slices PRIVATE include)
target_include_directories(map_slices SYSTEM PRIVATE ${OCTOMAP_INCLUDE_DIRS})
target_link_libraries(map_slices ${OCTOMAP_LIBRARIES} ${OpenCV_LIBS})
install(TARGETS map_slices RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
