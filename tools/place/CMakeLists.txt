# dvslam-place: train / inspect / query / evaluate / benchmark the place-recognition vocabulary and database.
dvslam_executable(dvslam_place_tool OUTPUT dvslam-place
  SOURCES main.cpp bench.cpp eval.cpp loop_closure.cpp world_frames.cpp
  LIBS dvslam::place dvslam::vision dvslam::sim dvslam::eval dvslam::estimation dvslam::persist dvslam::proto opencv_imgcodecs
       CLI11::CLI11 nlohmann_json::nlohmann_json)
