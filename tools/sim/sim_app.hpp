#pragma once
// The logic of dvslam-sim, callable from tests.
#include <cstdint>
#include <string>
#include <vector>

namespace dvslam::tools {

struct SimAppOptions {
  std::string scenario{"paper"};
  std::vector<std::string> filters{"all"};
  int runs{1};
  std::uint64_t seed{1};
  std::string out{"out/sim"};
  std::string export_dir, from_dir;
  std::string dataset;              ///< "mrclam:PATH"
  std::vector<std::string> robots;  ///< "1".."5" or "all"
  std::string config;
  std::string association{"oracle"};
  bool no_plots{false};
  std::string log_level{"info"};
  // Offline visual SLAM (dvslam::offline): a rendered world or a rendered EuRoC-layout sequence.
  std::string world;     ///< built-in name or YAML path
  std::string sequence;  ///< folder written by `dvslam-world render --format euroc`, or kitti:DIR
  std::string odometry;  ///< wheel | oxts | visual | none (empty: wheel for worlds, visual for KITTI)
  std::vector<std::string> odometry_dropouts;  ///< "A:B" (s): wheel odometry withheld in [A, B)
  std::string point_errors;  ///< --world: CSV of every stereo point's error against its true point
  std::string extrinsics{"ground"};  ///< kitti: the robot frame from the road plane, or the raw calibration
  int laps{0};           ///< 0: the world's
  bool mono{false};
  double seconds{0};     ///< 0: everything
  bool no_moving_objects{false};
  /// --world: map (two laps, the first filter), save the map, then start this many sessions without an
  /// initial pose at places spread over a third lap (relocalize_trials.hpp). 0: off.
  int relocalize_trials{0};
  /// --sequence kitti:DIR --relocalize-trials: session 1 maps frames [0, M), session 2 is the rest.
  int map_frames{41};
  int map_from{0};  ///< the first mapped frame (> 0: session 2 is the frames before it)
};

/// Returns the process exit code (0 on success); throws on configuration errors.
int run_sim_app(const SimAppOptions& options);

}  // namespace dvslam::tools
