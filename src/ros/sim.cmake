# ROS part of module `sim`: the mav_simulator node (ros/mav_simulator.h), its rostest, and
# the dynamics benchmark (declared here because scripts/bench lists the benchmarks of
# src/<module>/module.cmake and src/ros/*.cmake only; it links no ROS).
add_executable(bench_dynamics bench/dynamics.cpp)
target_link_libraries(bench_dynamics active_mvs_sim)
target_compile_definitions(bench_dynamics PRIVATE AMVS_URDF_DIR="${CMAKE_CURRENT_SOURCE_DIR}/urdf")
