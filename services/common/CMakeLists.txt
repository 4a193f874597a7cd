dvslam_library(service
  SOURCES src/service.cpp
  PUBLIC dvslam::core dvslam::transport
  PRIVATE CLI11::CLI11)

# Calibration on the wire (camera_info pairs): used by camera_capture and feature_frontend.
dvslam_library(service_camera
  SOURCES src/camera_info.cpp
  PUBLIC dvslam::core dvslam::vision)
