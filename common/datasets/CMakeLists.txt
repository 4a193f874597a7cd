# common/datasets — readers (and writers) of public dataset layouts: EuRoC MAV, KITTI odometry, TUM
# trajectories, plus the odometry CSV the simulator writes, and their stereo calibration files (into
# vision::StereoCalibration, so datasets depends on vision). One library, a plain source list.
dvslam_library(datasets
  SOURCES
    src/text_io.cpp
    src/tum.cpp
    src/euroc.cpp
    src/kitti.cpp
    src/kitti_raw.cpp
    src/odometry_csv.cpp
    src/stereo_calibration.cpp
  PUBLIC dvslam::core dvslam::vision Eigen3::Eigen opencv_core
  PRIVATE opencv_imgcodecs opencv_imgproc yaml-cpp)

# MRCLAM (issue #3): its own target, it converts to estimation sequences.
dvslam_library(datasets_mrclam
  SOURCES
    src/mrclam.cpp
    src/mrclam_sequence.cpp
  PUBLIC dvslam::core dvslam::estimation)
