dvslam_gtest(test_estimation_models
  SOURCES test_models.cpp test_chi2.cpp test_slam_pipeline.cpp
  LIBS dvslam::estimation)

dvslam_gtest(test_estimation_filters
  SOURCES test_slam_state.cpp test_svsf_gain.cpp test_filters.cpp test_options.cpp
  LIBS dvslam::estimation dvslam::sim_paper)

dvslam_gtest(test_estimation_information
  SOURCES test_eif.cpp test_seif.cpp test_seif_block_sparse.cpp test_seif_pipeline.cpp
  LIBS dvslam::estimation)

# The benchmark world of bench/estimators and the tool itself.
dvslam_gtest(test_estimation_seif_bench
  SOURCES test_seif_scale_world.cpp ${PROJECT_SOURCE_DIR}/bench/estimators/scale_world.cpp
  LIBS dvslam::estimation nlohmann_json::nlohmann_json)
target_include_directories(test_estimation_seif_bench PRIVATE ${PROJECT_SOURCE_DIR}/bench/estimators)
add_dependencies(test_estimation_seif_bench dvslam_bench_estimators)

# EIF / SEIF accuracy on the paper scenario and MRCLAM (long: label accuracy).
dvslam_gtest(test_estimation_seif_accuracy
  SOURCES test_seif_accuracy.cpp
  LIBS dvslam::estimation dvslam::sim_paper dvslam::datasets_mrclam dvslam::eval
  LABELS accuracy TIMEOUT 900)

# Monocular inverse-depth models (§4.2) and the filters on pixel observations.
dvslam_gtest(test_estimation_mono
  SOURCES test_inverse_depth.cpp test_pipeline_assembly.cpp
  LIBS dvslam::estimation)

# The visual motion prior (no wheel odometry, dropouts) and the lateral velocity of the motion model.
dvslam_gtest(test_estimation_visual
  SOURCES test_visual_motion.cpp test_visual_motion_refit.cpp
  LIBS dvslam::estimation)
