# Module `planning`: the planner's solvers (GTSP large-neighbourhood search, CMA-ES), the
# GTSPLIB reader and the planners built on them: the Circular baseline and the paper's
# planner (view sampling, collision-free paths through OMPL, the exploration loop, the target
# surfaces of PAPER.md V.B on eval's screened Poisson mesher, the inspection tour, the CMA-ES
# trajectory optimiser and the local planner that joins them). No ROS.
# See docs/solvers.md and docs/planner.md. (Eigen comes from the top-level
# include_directories; std::thread needs no extra library with glibc >= 2.34.)
# OMPL (Debian libompl-dev) stays private: its headers are only in path_planner.cpp.
# eval comes before planning (docs/architecture.md): CMakeLists.txt includes it first.
find_package(ompl REQUIRED)
add_library(active_mvs_planning
  src/planning/gtsp.cpp
  src/planning/gtsp_io.cpp
  src/planning/cmaes.cpp
  src/planning/circular_planner.cpp
  src/planning/view_pose.cpp
  src/planning/view_sampling.cpp
  src/planning/path_planner.cpp
  src/planning/exploration_planner.cpp
  src/planning/inspection_planner.cpp
  src/planning/target_surface.cpp
  src/planning/trajectory_optimizer.cpp
  src/planning/local_planner.cpp
  src/planning/baseline_planners.cpp
)
target_include_directories(active_mvs_planning PUBLIC include)
target_include_directories(active_mvs_planning SYSTEM PRIVATE ${OMPL_INCLUDE_DIRS})
target_link_libraries(active_mvs_planning PUBLIC active_mvs_eval active_mvs_surfel
  active_mvs_volumetric active_mvs_common PRIVATE ${OMPL_LIBRARIES})

# Command-line tool: gtsp_solve FILE --time S --seed N
add_executable(gtsp_solve src/planning/gtsp_solve_main.cpp)
target_link_libraries(gtsp_solve active_mvs_planning)

# Benchmarks (scripts/bench gtsp runs bench_gtsp; scripts/bench cmaes runs bench/cmaes.py,
# which drives bench_cmaes and python3-cmaes side by side).
add_executable(bench_gtsp bench/gtsp.cpp)
target_link_libraries(bench_gtsp active_mvs_planning)
target_compile_definitions(bench_gtsp PRIVATE AMVS_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
add_executable(bench_cmaes bench/cmaes.cpp)
target_link_libraries(bench_cmaes active_mvs_planning)

install(TARGETS active_mvs_planning gtsp_solve bench_gtsp bench_cmaes
  ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

if(CATKIN_ENABLE_TESTING)
  catkin_add_gtest(test_planning
    test/unit/planning/test_gtsp.cpp
    test/unit/planning/test_gtsp_io.cpp
    test/unit/planning/test_cmaes.cpp
    test/unit/planning/test_circular_planner.cpp
    test/unit/planning/test_exploration.cpp
    test/unit/planning/test_inspection.cpp
    test/unit/planning/test_target_surface.cpp
    test/unit/planning/test_trajectory_optimizer.cpp
    test/unit/planning/test_local_planner.cpp
    test/unit/planning/test_baseline_planners.cpp
  )
  target_link_libraries(test_planning active_mvs_planning gtest_main gtest)
  target_compile_definitions(test_planning PRIVATE AMVS_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
endif()

# Benchmark (scripts/bench planner [SCENE] [TRIALS]): global planning steps on a map the
# bench records from the simulator's true depth along a partial flight.
add_executable(bench_planner bench/planner.cpp)
target_link_libraries(bench_planner active_mvs_planning active_mvs_sim)
target_compile_definitions(bench_planner PRIVATE AMVS_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
add_executable(bench_explore bench/explore.cpp)
target_link_libraries(bench_explore active_mvs_planning active_mvs_sim)
target_compile_definitions(bench_explore PRIVATE AMVS_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")

# Benchmark: target surface extraction (PAPER.md V.B) on a surfel model,
# bench_target_surface MODEL_SURFELS.ply [OUT_POINTS.ply] (docs/planner.md).
add_executable(bench_target_surface bench/target_surface.cpp)
target_link_libraries(bench_target_surface active_mvs_planning)
# Benchmark (bench_trajopt): CMA-ES trajectory optimisation of local path segments (PAPER.md
# V.D) on a synthetic box world; last line `trajopt: segments=... solve_s_median=...`.
add_executable(bench_trajopt bench/trajopt.cpp)
target_link_libraries(bench_trajopt active_mvs_planning)
target_include_directories(bench_trajopt PRIVATE test/unit/planning)
install(TARGETS bench_planner bench_explore bench_target_surface bench_trajopt
  RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
