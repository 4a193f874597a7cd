dvslam_library(service
  SOURCES src/service.cpp
  PUBLIC dvslam::core dvslam::transport
  PRIVATE CLI11::CLI11)
