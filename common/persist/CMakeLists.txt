dvslam_library(persist
  SOURCES src/file.cpp
  PUBLIC dvslam::core
  PRIVATE dvslam::proto)
