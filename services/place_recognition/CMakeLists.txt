dvslam_library(place_recognition
  SOURCES src/place_recognition.cpp
  PUBLIC dvslam::service dvslam::place dvslam::runtime)
dvslam_executable(place_recognition_main OUTPUT dvslam-place-recognition
  SOURCES src/main.cpp
  LIBS dvslam::place_recognition)
