# dvslam-features: stereo export; `bench` and `frontend` run dvslam-bench-features (bench/features).
dvslam_executable(dvslam_features_tool OUTPUT dvslam-features
  SOURCES main.cpp stereo_export.cpp
  LIBS dvslam::vision dvslam::sim dvslam::datasets CLI11::CLI11 nlohmann_json::nlohmann_json ${OpenCV_LIBS})
target_include_directories(dvslam_features_tool PRIVATE ${PROJECT_SOURCE_DIR}/tools)
add_dependencies(dvslam_features_tool dvslam_bench_features)
