# common/place — place recognition (ALGORITHMS.md §9): vocabulary tree, keyframe database with inverted
# file, geometric verification, landmark descriptor store, their files; descriptor sources (our SURF, KAZE).
dvslam_library(place
  SOURCES src/vocabulary.cpp src/features.cpp src/verification.cpp src/database.cpp src/store.cpp src/landmark_store.cpp
          src/extractor.cpp
  PUBLIC dvslam::core dvslam::vision Eigen3::Eigen opencv_core opencv_features2d opencv_calib3d
  PRIVATE dvslam::persist dvslam::proto)
