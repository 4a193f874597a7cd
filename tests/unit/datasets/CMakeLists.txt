# unit tests of common/datasets: the readers on the shared real data (../shared/data), writer round
# trips and corrupt files.
dvslam_gtest(test_datasets
  SOURCES test_tum.cpp test_euroc.cpp test_kitti.cpp test_kitti_raw.cpp test_stereo_calibration.cpp
  LIBS dvslam::datasets ${OpenCV_LIBS})
dvslam_gtest(test_datasets_mrclam
  SOURCES test_mrclam.cpp
  LIBS dvslam::datasets_mrclam)
