# common/checkpoint — estimator checkpoint files (idl/proto/checkpoint.proto) on top of common/persist.
# A separate library so that persist stays independent of estimation. Pure C++ (no DDS).
dvslam_library(checkpoint
  SOURCES src/checkpoint.cpp src/writer.cpp src/map_file.cpp
  PUBLIC dvslam::core dvslam::estimation
  PRIVATE dvslam::persist dvslam::proto Threads::Threads)
