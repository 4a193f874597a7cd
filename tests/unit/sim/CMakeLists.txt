# unit tests of common/sim (issue #5). test_sim_render holds the acceptance tests of the renderer
# (geometry, determinism, feature content); test_sim_tool runs the dvslam-world binary end to end.
dvslam_gtest(test_sim
  SOURCES test_trajectory.cpp test_odometry.cpp test_world.cpp
  LIBS dvslam::sim)

dvslam_gtest(test_sim_render
  SOURCES test_renderer.cpp test_determinism.cpp test_features.cpp
  LIBS dvslam::sim ${OpenCV_LIBS}
  TIMEOUT 600)

dvslam_gtest(test_sim_tool
  SOURCES test_world_tool.cpp
  LIBS dvslam::sim dvslam::datasets ${OpenCV_LIBS})
add_dependencies(test_sim_tool dvslam_world_tool)

dvslam_gtest(test_sim_paper
  SOURCES test_paper_scenario.cpp
  LIBS dvslam::sim_paper)
