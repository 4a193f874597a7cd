dvslam_library(estimation
  SOURCES
    src/block_sparse.cpp
    src/chi2.cpp
    src/eif.cpp
    src/measurement_models.cpp
    src/motion_model.cpp
    src/seif.cpp
  PUBLIC dvslam::core Eigen3::Eigen)
