# unit tests of common/place
dvslam_gtest(test_place_vocabulary SOURCES test_vocabulary.cpp LIBS dvslam::place dvslam::persist opencv_imgcodecs opencv_imgproc)
dvslam_gtest(test_place_verification SOURCES test_verification.cpp LIBS dvslam::place)
dvslam_gtest(test_place_database SOURCES test_database.cpp LIBS dvslam::place dvslam::persist)
dvslam_gtest(test_place_store SOURCES test_store.cpp LIBS dvslam::place)
dvslam_gtest(test_place_landmark_store SOURCES test_landmark_store.cpp LIBS dvslam::place)
dvslam_gtest(test_place_tool SOURCES test_tool.cpp LIBS nlohmann_json::nlohmann_json)
add_dependencies(test_place_tool dvslam_place_tool dvslam_bench_place)
dvslam_gtest(test_place_real_kitti SOURCES test_real_kitti.cpp LIBS dvslam::place opencv_imgcodecs)
dvslam_gtest(test_place_loop_closure SOURCES test_loop_closure.cpp LIBS dvslam::place dvslam::estimation)
# issue #7 acceptance on the default world's two laps (several minutes): label accuracy
dvslam_gtest(test_place_eval_two_laps SOURCES test_eval_two_laps.cpp LIBS nlohmann_json::nlohmann_json
  LABELS accuracy TIMEOUT 1800)
add_dependencies(test_place_eval_two_laps dvslam_place_tool dvslam_vocabulary)
