dvslam_gtest(test_estimation_models
  SOURCES test_models.cpp test_chi2.cpp
  LIBS dvslam::estimation)
