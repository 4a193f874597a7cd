# dvslam-features: feature benchmarks (SURF vs OpenCV SIFT/ORB/AKAZE), stereo export, front-end timing.
dvslam_executable(dvslam_features_tool OUTPUT dvslam-features
  SOURCES main.cpp bench.cpp stereo_export.cpp frontend_bench.cpp
  LIBS dvslam::vision dvslam::sim dvslam::datasets CLI11::CLI11 nlohmann_json::nlohmann_json ${OpenCV_LIBS})
