dvslam_library(estimator
  SOURCES src/estimator.cpp
  PUBLIC dvslam::service dvslam::runtime)
dvslam_executable(estimator_main OUTPUT dvslam-estimator
  SOURCES src/main.cpp
  LIBS dvslam::estimator)
