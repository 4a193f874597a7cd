dvslam_library(estimation
  SOURCES
    src/chi2.cpp
    src/measurement_models.cpp
    src/motion_model.cpp
    src/slam_pipeline.cpp
  PUBLIC dvslam::core Eigen3::Eigen)
