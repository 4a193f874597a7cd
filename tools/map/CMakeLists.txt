# dvslam-map: save an estimator's map to a map file (from a checkpoint) and say what a map file holds.
dvslam_executable(dvslam_map_tool OUTPUT dvslam-map
  SOURCES main.cpp
  LIBS dvslam::checkpoint dvslam::estimation dvslam::localization CLI11::CLI11 nlohmann_json::nlohmann_json)
