dvslam_gtest(test_localization
  SOURCES test_localizer.cpp test_map_merge.cpp
  LIBS dvslam::localization)
