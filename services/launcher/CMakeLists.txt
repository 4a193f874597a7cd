dvslam_library(launcher
  SOURCES src/deployment.cpp src/supervisor.cpp src/evaluator.cpp src/report.cpp
  PUBLIC dvslam::core dvslam::transport
  PRIVATE dvslam::eval nlohmann_json::nlohmann_json)
dvslam_executable(launcher_main OUTPUT dvslam-launch
  SOURCES src/main.cpp
  LIBS dvslam::launcher dvslam::service CLI11::CLI11 nlohmann_json::nlohmann_json)
