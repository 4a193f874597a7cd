# dvslam-world: render synthetic stereo sequences (EuRoC / KITTI layout), previews and the renderer benchmark.
dvslam_executable(dvslam_world_tool OUTPUT dvslam-world
  SOURCES main.cpp
  LIBS dvslam::sim dvslam::datasets CLI11::CLI11 nlohmann_json::nlohmann_json ${OpenCV_LIBS})
