dvslam_library(estimation
  SOURCES
    src/chi2.cpp
    src/measurement_models.cpp
    src/motion_model.cpp
    src/slam_pipeline.cpp
    src/odometry_integrator.cpp
    src/slam_state.cpp
    src/covariance_filter.cpp
    src/data_association.cpp
    src/svsf_gain.cpp
    src/ekf.cpp
    src/svsf.cpp
    src/asvsf.cpp
    src/dead_reckoning.cpp
    src/filter_factory.cpp
    src/sequence.cpp
  PUBLIC dvslam::core Eigen3::Eigen)
