# Benchmarks: google-benchmark binaries or JSON-printing tools; run by bench/run_all.sh.

# The MRPT peer benchmark (MRPT's EKF-SLAM on MRCLAM beside ours): optional, only when libmrpt-slam-dev
# is installed (./dvslam bench installs it); never needed by the rest of the build.
find_package(mrpt-slam QUIET)
if(mrpt-slam_FOUND)
  dvslam_executable(dvslam_mrpt_peer OUTPUT dvslam-mrpt-peer
    SOURCES mrpt_peer/main.cpp
    LIBS dvslam::datasets_mrclam dvslam::eval mrpt::slam CLI11::CLI11)
else()
  message(STATUS "dvslam: MRPT (mrpt-slam) not found: the MRPT peer benchmark is not built")
endif()
