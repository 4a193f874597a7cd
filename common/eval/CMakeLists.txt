# common/eval — running a filter over a sequence, the map error, metrics (RMSE, ATE, NEES), reports
# (JSON, Markdown, CSV) and plots (OpenCV PNG).
dvslam_library(eval
  SOURCES
    src/run_sequence.cpp
    src/map_error.cpp
    src/metrics.cpp
    src/report.cpp
    src/plot.cpp
    src/figures.cpp
    src/trajectory_metrics.cpp
  PUBLIC dvslam::core dvslam::estimation nlohmann_json::nlohmann_json opencv_core opencv_imgproc
  PRIVATE opencv_imgcodecs)
