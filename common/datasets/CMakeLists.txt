# common/datasets — readers. MRCLAM (this target); EuRoC / KITTI / TUM readers live in the `datasets`
# target (another issue); the lead merges the two lists.
dvslam_library(datasets_mrclam
  SOURCES
    src/mrclam.cpp
    src/mrclam_sequence.cpp
  PUBLIC dvslam::core dvslam::estimation)
