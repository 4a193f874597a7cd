# common/vision — the visual front-end library (ALGORITHMS.md §3.2, §4.2, §7, §8): SURF, matching,
# calibration + rectification, stereo triangulation, tracking, the stereo front-end.
dvslam_library(vision
  SOURCES
    src/integral_image.cpp
    src/thread_pool.cpp
    src/surf.cpp
    src/surf_detector.cpp
    src/surf_descriptor.cpp
    src/matching.cpp
    src/calibration.cpp
    src/stereo.cpp
    src/tracking.cpp
    src/motion.cpp
    src/image.cpp
    src/frontend.cpp
    src/ground_plane.cpp
  PUBLIC dvslam::core Eigen3::Eigen ${OpenCV_LIBS}
  PRIVATE Threads::Threads)
