#pragma once
// Subcommands of dvslam-features (each returns the process exit code); its benchmarks are
// bench/features (dvslam-bench-features).
#include <string>

namespace dvslam::tools::features {

struct StereoArgs {
  std::string left, right, calib, out_dir, config;
  int width{0}, height{0};  // for KITTI calib.txt
  std::string frame{"camera"};
};
int run_stereo(const StereoArgs& a);

}  // namespace dvslam::tools::features
