# common/sim — the paper's landmark-only scenario (§10). The image renderer / world lives in the
# `sim` target (another issue); the lead merges the two lists.
dvslam_library(sim_paper
  SOURCES
    src/paper_scenario.cpp
    src/paper_io.cpp
  PUBLIC dvslam::core dvslam::estimation
  PRIVATE yaml-cpp)
