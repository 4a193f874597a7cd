#pragma once
// The benchmarks of dvslam-bench-features (each returns the process exit code).
#include <string>
#include <vector>

#include <ctime>

namespace dvslam::tools::features {

/// CPU time of the calling thread (ms). Everything timed here runs on one thread, so this is the work
/// of one core, insensitive to other processes competing for the CPU (wall time is reported too).
inline double thread_cpu_ms() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e3 + static_cast<double>(ts.tv_nsec) * 1e-6;
}

struct BenchArgs {
  std::vector<std::string> image_dirs;
  std::string out{"out/bench/features.json"};
  int repeats{3};
  int max_images{20};
  double ratio{0.8};
};
int run_bench(const BenchArgs& a);

struct FrontendArgs {
  std::string left, right, calib, config;
  std::string size;                // WxH: resize + centre-crop the pair (and its calibration) to this size
  std::string euroc;               // a EuRoC mav0 directory: run its stereo sequence
  std::string world;               // a synthetic world (built-in name or YAML): render consecutive frames
  std::vector<std::string> kitti;  // KITTI folders (odometry or raw layout): full-size consecutive pairs, no odometry
  double world_start_s{2.0};
  int frames{30};
  std::string out{"out/bench/frontend.json"};
};
int run_frontend(const FrontendArgs& a);

}  // namespace dvslam::tools::features
