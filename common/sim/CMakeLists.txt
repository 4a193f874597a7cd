# common/sim — synthetic worlds, trajectories, odometry and the stereo renderer (issue #5).
# Built-in worlds: every YAML in DVSLAM_SIM_WORLDS is embedded into the library at build time.

set(DVSLAM_SIM_WORLDS
  ${CMAKE_CURRENT_SOURCE_DIR}/worlds/office_loop.yaml
  ${CMAKE_CURRENT_SOURCE_DIR}/worlds/twin_loops.yaml
)
set(DVSLAM_SIM_EMBEDDED ${CMAKE_CURRENT_BINARY_DIR}/generated/embedded_worlds.cpp)
add_custom_command(
  OUTPUT ${DVSLAM_SIM_EMBEDDED}
  COMMAND ${CMAKE_COMMAND} -DOUTPUT=${DVSLAM_SIM_EMBEDDED} "-DINPUTS=${DVSLAM_SIM_WORLDS}"
          -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/embed_worlds.cmake
  DEPENDS ${DVSLAM_SIM_WORLDS} ${CMAKE_CURRENT_SOURCE_DIR}/cmake/embed_worlds.cmake
  COMMENT "Embedding the built-in worlds (common/sim/worlds/*.yaml)"
  VERBATIM)

dvslam_library(sim
  SOURCES
    src/trajectory.cpp
    src/odometry.cpp
    src/texture.cpp
    src/world.cpp
    src/renderer.cpp
    src/preview.cpp
    ${DVSLAM_SIM_EMBEDDED}
  PUBLIC dvslam::core Eigen3::Eigen opencv_core opencv_imgproc
  PRIVATE yaml-cpp)

# The paper's landmark-only scenario (issue #3, §10): its own target, it depends on estimation.
dvslam_library(sim_paper
  SOURCES
    src/paper_scenario.cpp
    src/paper_io.cpp
  PUBLIC dvslam::core dvslam::estimation
  PRIVATE yaml-cpp)
