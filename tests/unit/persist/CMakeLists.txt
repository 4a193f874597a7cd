dvslam_gtest(test_persist SOURCES test_file.cpp LIBS dvslam::persist)
