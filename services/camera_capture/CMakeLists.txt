dvslam_library(camera_capture
  SOURCES src/camera_capture.cpp src/sources.cpp
  PUBLIC dvslam::service dvslam::service_camera dvslam::vision dvslam::sim dvslam::datasets ${OpenCV_LIBS})
dvslam_executable(camera_capture_main OUTPUT dvslam-camera-capture
  SOURCES src/main.cpp
  LIBS dvslam::camera_capture)
