# common/localization — localization in a saved map (issue 20): relocalization without an initial pose
# (descriptor matching against the map + stereo PnP), pose-only tracking with the map fixed, the
# tracking status. Pure C++ (no DDS).
dvslam_library(localization
  SOURCES src/localizer.cpp
  PUBLIC dvslam::core dvslam::estimation dvslam::vision Eigen3::Eigen)
