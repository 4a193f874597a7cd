dvslam_executable(dvslam_bench_estimators OUTPUT dvslam-bench-estimators
  SOURCES main.cpp scale_world.cpp
  LIBS dvslam::estimation CLI11::CLI11 nlohmann_json::nlohmann_json)
