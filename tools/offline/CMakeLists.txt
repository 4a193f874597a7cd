# dvslam::offline — offline visual SLAM runs: world/sequence → front-end → SlamPipeline → metrics
# (issue #6). Used by dvslam-sim --world / --sequence, the tests and the place-recognition tools.
dvslam_library(offline
  SOURCES
    src/offline_run.cpp
    src/report.cpp
  PUBLIC dvslam::vision dvslam::runtime dvslam::estimation dvslam::sim dvslam::eval dvslam::datasets nlohmann_json::nlohmann_json)
