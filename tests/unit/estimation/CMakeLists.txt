dvslam_gtest(test_estimation_models
  SOURCES test_models.cpp test_chi2.cpp test_slam_pipeline.cpp
  LIBS dvslam::estimation)
