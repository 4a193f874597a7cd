dvslam_library(feature_frontend
  SOURCES src/feature_frontend.cpp
  PUBLIC dvslam::service dvslam::service_camera dvslam::runtime dvslam::estimation
  PRIVATE dvslam::datasets)
dvslam_executable(feature_frontend_main OUTPUT dvslam-feature-frontend
  SOURCES src/main.cpp
  LIBS dvslam::feature_frontend)
