# Module `sim`, vehicle part: URDF model (urdfdom + tinyxml2), Bullet rigid-body dynamics
# and collisions, the geometric controller, the reference generator and the lockstep gate.
# Bullet is used in double precision (bullet-float64); its headers stay inside
# src/sim/vehicle_dynamics.cpp, which alone gets BT_USE_DOUBLE_PRECISION.
find_package(PkgConfig REQUIRED)
pkg_check_modules(AMVS_BULLET REQUIRED bullet-float64)
pkg_check_modules(AMVS_URDFDOM REQUIRED urdfdom tinyxml2)

list(APPEND AMVS_SIM_SOURCES
  src/sim/vehicle_model.cpp
  src/sim/vehicle_dynamics.cpp
  src/sim/geometric_controller.cpp
  src/sim/reference_generator.cpp
  src/sim/vehicle_simulator.cpp
  src/sim/segment_occlusion.cpp
)
set_source_files_properties(src/sim/vehicle_dynamics.cpp src/sim/segment_occlusion.cpp PROPERTIES
  COMPILE_DEFINITIONS BT_USE_DOUBLE_PRECISION)
list(APPEND AMVS_SIM_SYSTEM_INCLUDES ${AMVS_BULLET_INCLUDE_DIRS} ${AMVS_URDFDOM_INCLUDE_DIRS})
list(APPEND AMVS_SIM_LINK ${AMVS_BULLET_LINK_LIBRARIES} ${AMVS_URDFDOM_LINK_LIBRARIES})

install(DIRECTORY urdf DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})

if(CATKIN_ENABLE_TESTING)
  catkin_add_gtest(test_sim_vehicle
    test/unit/sim/test_vehicle_model.cpp
    test/unit/sim/test_vehicle_dynamics.cpp
    test/unit/sim/test_vehicle_simulator.cpp
  )
  target_link_libraries(test_sim_vehicle active_mvs_sim gtest_main gtest)
  target_compile_definitions(test_sim_vehicle PRIVATE
    AMVS_URDF_DIR="${CMAKE_CURRENT_SOURCE_DIR}/urdf")
endif()
# The dynamics benchmark (bench/dynamics.cpp) is declared in src/ros/sim.cmake.
