dvslam_library(odometry_bridge
  SOURCES src/odometry_bridge.cpp
  PUBLIC dvslam::service dvslam::estimation dvslam::sim dvslam::datasets)
dvslam_executable(odometry_bridge_main OUTPUT dvslam-odometry-bridge
  SOURCES src/main.cpp
  LIBS dvslam::odometry_bridge)
