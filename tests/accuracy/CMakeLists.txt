# accuracy tests (label: accuracy)
dvslam_gtest(test_estimation_accuracy
  SOURCES test_estimation_accuracy.cpp
  LIBS dvslam::sim_paper dvslam::datasets_mrclam dvslam::eval
  LABELS accuracy TIMEOUT 600)
# dvslam-sim is run by the test: build it first.
add_dependencies(test_estimation_accuracy dvslam_sim_tool)
dvslam_gtest(test_offline_accuracy
  SOURCES test_offline_accuracy.cpp
  LIBS dvslam::offline
  LABELS accuracy TIMEOUT 600)
# Real camera sequences (KITTI 06 and raw 0005), visual-only, against libviso2's figures (issue #25).
dvslam_gtest(test_kitti_accuracy
  SOURCES test_kitti_accuracy.cpp
  LIBS dvslam::offline
  LABELS accuracy TIMEOUT 600)
# Map, save, come back, relocalize (issue 20): dvslam-sim --relocalize-trials on the default world.
dvslam_gtest(test_relocalization_accuracy
  SOURCES test_relocalization_accuracy.cpp
  LIBS dvslam::checkpoint
  LABELS accuracy TIMEOUT 600)
add_dependencies(test_relocalization_accuracy dvslam_sim_tool)
