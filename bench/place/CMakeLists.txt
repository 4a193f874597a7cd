# dvslam-bench-place: query time with N keyframes, vocabulary load time (bench/bench_place.sh;
# `dvslam-place bench` runs it).
dvslam_executable(dvslam_bench_place OUTPUT dvslam-bench-place
  SOURCES main.cpp bench.cpp
  LIBS dvslam::place dvslam::persist dvslam::eval opencv_imgcodecs CLI11::CLI11 nlohmann_json::nlohmann_json)
