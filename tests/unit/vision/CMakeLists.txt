# unit tests of common/vision (real images from ../shared/data; see vision_test_util.hpp)
dvslam_gtest(test_vision
  SOURCES test_surf.cpp test_matching.cpp test_calibration.cpp test_stereo.cpp test_kitti_pose.cpp test_tracking.cpp test_frontend.cpp
          test_ground_plane.cpp
  LIBS dvslam::vision dvslam::datasets)

# Runs the dvslam-features binary and dvslam-bench-features (so they must be built first).
dvslam_gtest(test_features_tool
  SOURCES test_features_tool.cpp
  LIBS nlohmann_json::nlohmann_json ${OpenCV_LIBS})
add_dependencies(test_features_tool dvslam_features_tool dvslam_bench_features)

# The front-end on rendered frames of the synthetic world (common/sim ground truth).
dvslam_gtest(test_vision_world
  SOURCES test_world_frontend.cpp
  LIBS dvslam::vision dvslam::sim)

# The offline runner (tools/offline: renderer → front-end → SlamPipeline → metrics) on a few seconds.
dvslam_gtest(test_offline_runner
  SOURCES test_offline_runner.cpp
  LIBS dvslam::offline dvslam::runtime dvslam::service_camera)
