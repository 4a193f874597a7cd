dvslam_gtest(test_estimation_models
  SOURCES test_models.cpp test_chi2.cpp
  LIBS dvslam::estimation)

dvslam_gtest(test_estimation_information
  SOURCES test_eif.cpp test_seif.cpp test_seif_block_sparse.cpp
  LIBS dvslam::estimation)
