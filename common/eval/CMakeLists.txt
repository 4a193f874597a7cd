# common/eval — metrics (RMSE, ATE, NEES), reports (JSON, Markdown, CSV) and plots (OpenCV PNG).
dvslam_library(eval
  SOURCES
    src/metrics.cpp
    src/report.cpp
    src/plot.cpp
    src/figures.cpp
    src/trajectory_metrics.cpp
  PUBLIC dvslam::core dvslam::estimation nlohmann_json::nlohmann_json opencv_core opencv_imgproc
  PRIVATE opencv_imgcodecs)
