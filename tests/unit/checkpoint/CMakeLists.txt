dvslam_gtest(test_checkpoint SOURCES test_checkpoint.cpp
  LIBS dvslam::checkpoint dvslam::persist dvslam::estimation)
dvslam_gtest(test_map_file SOURCES test_map_file.cpp
  LIBS dvslam::checkpoint dvslam::persist dvslam::estimation nlohmann_json::nlohmann_json)
add_dependencies(test_map_file dvslam_map_tool)
