# Module `eval`: the paper's reconstruction metrics (accuracy, completeness at 5/10/15 cm,
# precision and F-score) of a model against a scene's ground truth. No ROS.
# Screened Poisson meshing through PCL (libpcl-dev): its headers stay in poisson_mesher.cpp.
find_package(PCL REQUIRED COMPONENTS common search kdtree surface)
add_library(active_mvs_eval
  src/eval/surface_distance.cpp
  src/eval/metrics.cpp
  src/eval/poisson_mesher.cpp
)
target_include_directories(active_mvs_eval PUBLIC include)
target_include_directories(active_mvs_eval SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
target_compile_definitions(active_mvs_eval PRIVATE ${PCL_DEFINITIONS})
target_link_libraries(active_mvs_eval PUBLIC active_mvs_common Threads::Threads
  PRIVATE ${PCL_LIBRARIES})
target_compile_options(active_mvs_eval PRIVATE -O3)

# Tools: eval_model MODEL.ply GT_DIR [--json OUT.json]; poisson_mesh POINTS.ply OUT.ply
add_executable(eval_model src/eval/eval_model_main.cpp)
target_link_libraries(eval_model active_mvs_eval)
add_executable(poisson_mesh src/eval/poisson_mesh_main.cpp)
target_link_libraries(poisson_mesh active_mvs_eval)
# Benchmark (scripts/bench eval): the metrics on the church and capitol ground truths (exported
# through the sim module's renderer when it has one) and on built meshes (bench/eval.cpp).
add_executable(bench_eval bench/eval.cpp)
string(FIND "${AMVS_SIM_SOURCES}" "renderer.cpp" amvs_eval_sim_renderer)
if(amvs_eval_sim_renderer GREATER -1)
  target_link_libraries(bench_eval active_mvs_eval active_mvs_sim)
  target_compile_definitions(bench_eval PRIVATE AMVS_HAVE_SIM_RENDERER
    AMVS_SCENES_DIR="${CMAKE_CURRENT_SOURCE_DIR}/scenes")
else()
  target_link_libraries(bench_eval active_mvs_eval)
endif()
install(TARGETS active_mvs_eval eval_model poisson_mesh bench_eval
  ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

if(CATKIN_ENABLE_TESTING)
  catkin_add_gtest(test_eval
    test/unit/eval/test_surface_distance.cpp
    test/unit/eval/test_metrics.cpp
    test/unit/eval/test_poisson_mesher.cpp
  )
  target_link_libraries(test_eval active_mvs_eval gtest_main gtest)
endif()
