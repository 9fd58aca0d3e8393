# Module `sim`: the simulated world (scene, renderer) and vehicle (dynamics, controller).
# Two parts contribute sources: src/sim/render.cmake (scenes, OSMesa renderer) and
# src/sim/vehicle.cmake (URDF, Bullet dynamics, controller, collisions). Each appends to
# AMVS_SIM_SOURCES / AMVS_SIM_LINK / AMVS_SIM_SYSTEM_INCLUDES and declares its own tests,
# benchmarks and tools (they may link active_mvs_sim, defined below).
set(AMVS_SIM_SOURCES "")
set(AMVS_SIM_LINK "")
set(AMVS_SIM_SYSTEM_INCLUDES "")
include(${CMAKE_CURRENT_SOURCE_DIR}/src/sim/render.cmake OPTIONAL)
include(${CMAKE_CURRENT_SOURCE_DIR}/src/sim/vehicle.cmake OPTIONAL)

if(AMVS_SIM_SOURCES)
  add_library(active_mvs_sim ${AMVS_SIM_SOURCES})
  target_include_directories(active_mvs_sim PUBLIC include)
  target_include_directories(active_mvs_sim SYSTEM PRIVATE ${AMVS_SIM_SYSTEM_INCLUDES})
  target_link_libraries(active_mvs_sim PUBLIC active_mvs_common ${AMVS_SIM_LINK})
  install(TARGETS active_mvs_sim
    ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
    LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
    RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
else()
  # No sources yet: an interface library keeps the module's name valid.
  add_library(active_mvs_sim INTERFACE)
  target_link_libraries(active_mvs_sim INTERFACE active_mvs_common)
endif()
