dvslam_gtest(test_core
  SOURCES test_pose.cpp test_pose_history.cpp test_camera.cpp test_config.cpp test_options.cpp test_stats.cpp
  LIBS dvslam::core)
