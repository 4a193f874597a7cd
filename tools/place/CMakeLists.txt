# dvslam-place: train / inspect / query / benchmark the place-recognition vocabulary and database.
dvslam_executable(dvslam_place_tool OUTPUT dvslam-place
  SOURCES main.cpp bench.cpp
  LIBS dvslam::place dvslam::persist dvslam::proto opencv_imgcodecs CLI11::CLI11 nlohmann_json::nlohmann_json)
