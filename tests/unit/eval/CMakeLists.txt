# unit tests of common/eval
dvslam_gtest(test_eval
  SOURCES test_eval.cpp test_trajectory_metrics.cpp
  LIBS dvslam::eval dvslam::datasets opencv_imgcodecs)

# run_sequence on the paper scenario and the map error.
dvslam_gtest(test_eval_run_sequence
  SOURCES test_run_sequence.cpp
  LIBS dvslam::eval dvslam::sim_paper)
