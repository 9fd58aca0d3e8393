# Module `sim`, render part: scenes (YAML, assimp meshes, Gazebo model folders, procedural
# generators, ground truth export) and the OSMesa offscreen renderer. OSMesa, assimp,
# yaml-cpp and tinyxml2 headers stay inside the .cpp files (the public headers are plain
# Eigen/OpenCV).
find_package(PkgConfig REQUIRED)
pkg_check_modules(AMVS_OSMESA REQUIRED osmesa)
pkg_check_modules(AMVS_ASSIMP REQUIRED assimp)
pkg_check_modules(AMVS_YAMLCPP REQUIRED yaml-cpp)
pkg_check_modules(AMVS_TINYXML2 REQUIRED tinyxml2)

list(APPEND AMVS_SIM_SOURCES
  src/sim/scene.cpp
  src/sim/scene_yaml.cpp
  src/sim/mesh_import.cpp
  src/sim/gazebo_model.cpp
  src/sim/procedural_texture.cpp
  src/sim/procedural_scenes.cpp
  src/sim/ground_truth.cpp
  src/sim/renderer.cpp
)
# Only libOSMesa (it carries the GL entry points); linking libGL too would mix two GL
# dispatchers in one process.
list(APPEND AMVS_SIM_SYSTEM_INCLUDES ${AMVS_OSMESA_INCLUDE_DIRS} ${AMVS_ASSIMP_INCLUDE_DIRS}
  ${AMVS_YAMLCPP_INCLUDE_DIRS} ${AMVS_TINYXML2_INCLUDE_DIRS})
list(APPEND AMVS_SIM_LINK ${AMVS_OSMESA_LINK_LIBRARIES} ${AMVS_ASSIMP_LINK_LIBRARIES}
  ${AMVS_YAMLCPP_LINK_LIBRARIES} ${AMVS_TINYXML2_LINK_LIBRARIES})

install(DIRECTORY scenes DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})

# Tool: scene_tool export-gt SCENE.yaml OUT_DIR | render SCENE.yaml x y z yaw_deg OUT.png
add_executable(scene_tool src/sim/tools/scene_tool.cpp)
target_link_libraries(scene_tool active_mvs_sim)
install(TARGETS scene_tool RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

# Benchmark: stereo pair + depth of the church (scripts/bench render).
add_executable(bench_render bench/render.cpp)
target_link_libraries(bench_render active_mvs_sim)
target_compile_definitions(bench_render PRIVATE AMVS_SCENES_DIR="${CMAKE_CURRENT_SOURCE_DIR}/scenes")

if(CATKIN_ENABLE_TESTING)
  catkin_add_gtest(test_sim_render
    test/unit/sim/test_renderer.cpp
    test/unit/sim/test_scene_loading.cpp
    test/unit/sim/test_gazebo_model.cpp
  )
  target_link_libraries(test_sim_render active_mvs_sim gtest_main gtest)
  target_include_directories(test_sim_render PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src/sim)
  target_compile_definitions(test_sim_render PRIVATE
    AMVS_SCENES_DIR="${CMAKE_CURRENT_SOURCE_DIR}/scenes"
    AMVS_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/test/unit/sim/data"
    AMVS_GAZEBO_MODELS_DIR="${CMAKE_CURRENT_SOURCE_DIR}/test/data/gazebo_models"
    AMVS_ASSIMP_MODELS_DIR="/usr/share/assimp/models")
endif()
