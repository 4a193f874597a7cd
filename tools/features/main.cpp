// dvslam-features: stereo point export; `bench` and `frontend` run dvslam-bench-features (bench/features).
#include <CLI/CLI.hpp>

#include <opencv2/core.hpp>

#include <iostream>

#include "bench_alias.hpp"
#include "tool.hpp"

int main(int argc, char** argv) {
  using namespace dvslam::tools::features;
  CLI::App app{"dvslam-features: SURF (ALGORITHMS.md §7) benchmarks, stereo export and front-end timing"};
  app.require_subcommand(1);

  // The benchmarks are bench/features' dvslam-bench-features; `bench` (its `detectors`) and `frontend`
  // stay as aliases, same options.
  if (argc >= 2 && (std::string(argv[1]) == "bench" || std::string(argv[1]) == "frontend")) {
    std::vector<std::string> args{std::string(argv[1]) == "bench" ? "detectors" : "frontend"};
    args.insert(args.end(), argv + 2, argv + argc);
    return dvslam::tools::exec_sibling("dvslam-features", "dvslam-bench-features", args);
  }
  app.add_subcommand("bench",
                     "SURF vs OpenCV's detectors (runs dvslam-bench-features detectors with the same options)");

  StereoArgs s;
  auto* stereo = app.add_subcommand(
      "stereo", "stereo-match one pair with the front-end and write points.ply, matches.png, summary.json");
  std::vector<std::string> pair;
  stereo->add_option("--pair", pair, "left and right image")->required()->expected(2)->check(CLI::ExistingFile);
  stereo
      ->add_option("--calib", s.calib,
                   "calibration: EuRoC mav0 dir or sensor.yaml, KITTI calib.txt or pyslam txt, dvslam YAML")
      ->required()
      ->check(CLI::ExistingPath);
  stereo->add_option("--out", s.out_dir, "output directory")->required();
  stereo->add_option("--config", s.config, "front-end options YAML (StereoFrontendOptions)")->check(CLI::ExistingFile);
  stereo->add_option("--width", s.width, "image width (KITTI calib.txt only)");
  stereo->add_option("--height", s.height, "image height (KITTI calib.txt only)");
  stereo->add_option("--frame", s.frame, "frame of the PLY points: camera (rectified left) or robot")
      ->capture_default_str()
      ->check(CLI::IsMember({"camera", "robot"}));
  app.add_subcommand("frontend",
                     "front-end per-frame cost (runs dvslam-bench-features frontend with the same options)");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  // Single-threaded comparison: cv::setNumThreads(0) makes OpenCV run its parallel_for_ loops
  // sequentially on the calling thread; our SURF is single-threaded by default (threads: 1).
  cv::setNumThreads(0);
  try {
    if (*stereo) {
      s.left = pair[0];
      s.right = pair[1];
      return run_stereo(s);
    }
  } catch (const std::exception& e) {
    std::cerr << "dvslam-features: error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
