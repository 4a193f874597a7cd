# dvslam-bench-features: SURF vs OpenCV SIFT/ORB/AKAZE (detectors) and the front-end's per-frame cost
# (frontend) (bench/bench_features.sh; `dvslam-features bench` and `dvslam-features frontend` run it).
dvslam_executable(dvslam_bench_features OUTPUT dvslam-bench-features
  SOURCES main.cpp bench.cpp frontend_bench.cpp
  LIBS dvslam::vision dvslam::sim dvslam::datasets CLI11::CLI11 nlohmann_json::nlohmann_json ${OpenCV_LIBS})
