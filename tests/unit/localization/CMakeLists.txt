dvslam_gtest(test_localization
  SOURCES test_localizer.cpp
  LIBS dvslam::localization)
