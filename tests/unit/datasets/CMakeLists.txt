# unit tests of common/datasets
dvslam_gtest(test_datasets_mrclam
  SOURCES test_mrclam.cpp
  LIBS dvslam::datasets_mrclam)
