# dvslam-checkpoint: inspect and verify estimator checkpoint files (what a restarted estimator resumes from).
dvslam_executable(dvslam_checkpoint_tool OUTPUT dvslam-checkpoint
  SOURCES main.cpp
  LIBS dvslam::checkpoint CLI11::CLI11 nlohmann_json::nlohmann_json)
