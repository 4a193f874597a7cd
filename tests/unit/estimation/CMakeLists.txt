dvslam_gtest(test_estimation_models
  SOURCES test_models.cpp test_chi2.cpp
  LIBS dvslam::estimation)

dvslam_gtest(test_estimation_information
  SOURCES test_eif.cpp test_seif.cpp
  LIBS dvslam::estimation)
