dvslam_gtest(test_checkpoint SOURCES test_checkpoint.cpp
  LIBS dvslam::checkpoint dvslam::persist dvslam::estimation)
