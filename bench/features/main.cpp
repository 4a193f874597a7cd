// dvslam-bench-features: SURF against OpenCV's detectors and the per-frame cost of the stereo front-end
// (bench/bench_features.sh; `dvslam-features bench` and `dvslam-features frontend` run them too).
//   dvslam-bench-features detectors --images DIR... [--out features.json]
//   dvslam-bench-features frontend  --pair L R --calib FILE | --euroc DIR | --world NAME | --kitti DIR... [--out
//   frontend.json]
#include <CLI/CLI.hpp>

#include <opencv2/core.hpp>

#include <iostream>

#include "bench.hpp"

int main(int argc, char** argv) {
  using namespace dvslam::tools::features;
  CLI::App app{"dvslam-bench-features: SURF (ALGORITHMS.md §7) against OpenCV's detectors, front-end timing"};
  app.require_subcommand(1);

  BenchArgs b;
  auto* bench = app.add_subcommand(
      "detectors",
      "time surf, usurf (defaults: <= 1000 keypoints, 64-D), surf128, usurf128 (uncapped as SIFT, 128-D), OpenCV "
      "sift, orb, akaze on the same images (one thread) and measure the stereo inlier ratio on rectified pairs; "
      "writes a JSON array");
  bench
      ->add_option(
          "--images", b.image_dirs,
          "image directories; each is one image set. Pairs inside a set: X.png + X-R.png, or left.png + right.png")
      ->required()
      ->check(CLI::ExistingDirectory);
  bench->add_option("--out", b.out, "output JSON")->capture_default_str();
  bench->add_option("--repeats", b.repeats, "timed runs per image (after one warm-up)")
      ->capture_default_str()
      ->check(CLI::Range(1, 100));
  bench->add_option("--max-images", b.max_images, "images used per set")
      ->capture_default_str()
      ->check(CLI::Range(1, 10000));
  bench->add_option("--ratio", b.ratio, "Lowe ratio of the stereo inlier test")
      ->capture_default_str()
      ->check(CLI::Range(0.1, 1.0));

  FrontendArgs f;
  std::vector<std::string> fpair;
  auto* fe = app.add_subcommand("frontend",
                                "per-frame cost of the full stereo front-end (rectify, SURF on both images, stereo, "
                                "tracking) on one core; writes a JSON array");
  fe->add_option("--pair", fpair, "a stereo pair processed repeatedly (with --calib)")
      ->expected(2)
      ->check(CLI::ExistingFile);
  fe->add_option("--calib", f.calib, "calibration of --pair")->check(CLI::ExistingPath);
  fe->add_option("--size", f.size, "WxH: scale the pair to this height and centre-crop to this width (e.g. 640x480)");
  fe->add_option("--euroc", f.euroc, "a EuRoC mav0 directory: process its stereo sequence")
      ->check(CLI::ExistingDirectory);
  fe->add_option("--world", f.world, "a synthetic world (e.g. office_loop): consecutive rendered frames (640x480)");
  fe->add_option("--world-start", f.world_start_s, "--world: first frame time (s)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  fe->add_option(
        "--kitti", f.kitti,
        "KITTI folders (odometry or raw layout): consecutive full-size pairs tracked with the front-end's own motion "
        "prior (no odometry), as dvslam-sim --sequence kitti: runs them")
      ->check(CLI::ExistingDirectory);
  fe->add_option("--frames", f.frames, "frames timed per input")->capture_default_str()->check(CLI::Range(1, 100000));
  fe->add_option("--config", f.config, "front-end options YAML")->check(CLI::ExistingFile);
  fe->add_option("--out", f.out, "output JSON")->capture_default_str();

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  // Single-threaded comparison: cv::setNumThreads(0) makes OpenCV run its parallel_for_ loops
  // sequentially on the calling thread; our SURF is single-threaded by default (threads: 1).
  cv::setNumThreads(0);
  try {
    if (*bench) return run_bench(b);
    if (*fe) {
      if (fpair.empty() && f.euroc.empty() && f.world.empty() && f.kitti.empty()) {
        std::cerr << "dvslam-bench-features frontend: give --pair L R --calib FILE, --euroc DIR, --world NAME and/or "
                     "--kitti DIR\n";
        return 2;
      }
      if (!fpair.empty()) {
        if (f.calib.empty()) {
          std::cerr << "dvslam-bench-features frontend: --pair needs --calib\n";
          return 2;
        }
        f.left = fpair[0];
        f.right = fpair[1];
      }
      return run_frontend(f);
    }
  } catch (const std::exception& e) {
    std::cerr << "dvslam-bench-features: error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
