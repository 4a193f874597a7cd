# unit tests of common/eval
dvslam_gtest(test_eval
  SOURCES test_eval.cpp
  LIBS dvslam::eval opencv_imgcodecs)
