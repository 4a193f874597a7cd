dvslam_library(core
  SOURCES src/camera.cpp src/config.cpp src/options.cpp src/counters.cpp src/log.cpp src/messages.cpp src/pose_history.cpp src/rigid_fit.cpp
  PUBLIC Eigen3::Eigen spdlog::spdlog yaml-cpp)
