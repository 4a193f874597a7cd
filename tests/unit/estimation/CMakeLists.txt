dvslam_gtest(test_estimation_models
  SOURCES test_models.cpp test_chi2.cpp test_slam_pipeline.cpp
  LIBS dvslam::estimation)
dvslam_gtest(test_estimation_filters
  SOURCES test_slam_state.cpp test_svsf_gain.cpp test_filters.cpp
  LIBS dvslam::estimation dvslam::sim_paper)
# Monocular inverse-depth models (§4.2) and the filters on pixel observations.
dvslam_gtest(test_estimation_mono
  SOURCES test_inverse_depth.cpp
  LIBS dvslam::estimation)
