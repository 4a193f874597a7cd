# common/localization — localization in a saved map (issue 20): relocalization without an initial pose
# (descriptor matching against the map + stereo PnP), pose-only tracking with the map fixed, the
# tracking status; merging two maps (registration + fusion). Pure C++ (no DDS).
dvslam_library(localization
  SOURCES src/localizer.cpp src/map_merge.cpp
  PUBLIC dvslam::core dvslam::estimation dvslam::vision dvslam::checkpoint Eigen3::Eigen)
