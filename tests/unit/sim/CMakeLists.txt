# unit tests of common/sim
dvslam_gtest(test_sim_paper
  SOURCES test_paper_scenario.cpp
  LIBS dvslam::sim_paper)
