# unit tests of common/eval
dvslam_gtest(test_eval
  SOURCES test_eval.cpp test_trajectory_metrics.cpp
  LIBS dvslam::eval dvslam::datasets opencv_imgcodecs)
