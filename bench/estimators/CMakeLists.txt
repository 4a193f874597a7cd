dvslam_executable(dvslam_bench_estimators OUTPUT dvslam-bench-estimators
  SOURCES main.cpp scale_world.cpp
  LIBS dvslam::estimation CLI11::CLI11 nlohmann_json::nlohmann_json)

# dvslam-bench-seif-recovery: one exact SEIF mean recovery on a checkpointed state, CG vs Cholesky.
dvslam_executable(dvslam_bench_seif_recovery OUTPUT dvslam-bench-seif-recovery
  SOURCES seif_recovery.cpp
  LIBS dvslam::estimation dvslam::checkpoint CLI11::CLI11 nlohmann_json::nlohmann_json)
