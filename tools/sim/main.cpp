// dvslam-sim: runs the covariance-form SLAM filters (and any registered filter) on the paper's
// simulation (§10), on an exported CSV folder, or on the MRCLAM real data set, and writes
// metrics.json, comparison.md, trajectory.csv and plots.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <exception>
#include <iostream>

#include "sim_app.hpp"

int main(int argc, char** argv) {
  dvslam::tools::SimAppOptions opt;
  CLI::App app{
      "dvslam-sim: EKF-, SVSF- and ASVSF-SLAM (and every registered filter) on the paper's simulation, an exported\n"
      "scenario folder, the MRCLAM data set, or (--world / --sequence) the full visual pipeline on a rendered world.\n"
      "Writes DIR/metrics.json, comparison.md, trajectory.csv and plots (trajectory.png, rmse.png, psi.png, nees.png).",
      "dvslam-sim"};
  app.option_defaults()->always_capture_default();
  app.add_option("--scenario", opt.scenario, "paper | paper-mismatch")->check(CLI::IsMember({"paper", "paper-mismatch"}));
  app.add_option("--filter", opt.filters,
                 "ekf | svsf | asvsf | eif | seif | odometry | all (or a comma-separated list; 'all' = odometry + every SLAM filter)")
      ->delimiter(',');
  app.add_option("--runs", opt.runs, "Monte-Carlo runs (seeds S, S+1, ...)")->check(CLI::Range(1, 100000));
  app.add_option("--seed", opt.seed, "seed of the first run");
  app.add_option("--out", opt.out, "output directory");
  app.add_option("--export", opt.export_dir, "write the scenario of --seed as CSV to DIR (controls, observations, truth, noise) and exit");
  app.add_option("--from", opt.from_dir, "run on an exported folder instead of generating the scenario");
  app.add_option("--dataset", opt.dataset, "real data: mrclam:PATH (e.g. mrclam:../shared/data/mrclam/MRCLAM_Dataset6)");
  app.add_option("--robot", opt.robots, "MRCLAM robot(s) 1..5 (comma-separated, or 'all')")->delimiter(',');
  app.add_option("--config", opt.config, "YAML: scenario:, filter:, ekf:, svsf:, asvsf:, ..., mrclam:, frontend:, pipeline:, oxts: sections");
  app.add_option("--association", opt.association, "oracle (true ids) | nn (ids removed: Mahalanobis nearest neighbour)")
      ->check(CLI::IsMember({"oracle", "nn"}));
  app.add_option("--world", opt.world,
                 "offline visual SLAM on a rendered world (built-in name, e.g. office_loop, or a YAML file): renderer -> "
                 "stereo front-end -> SlamPipeline per filter");
  app.add_option("--sequence", opt.sequence,
                 "offline visual SLAM on a sequence: kitti:DIR (a KITTI odometry or raw folder) or a folder rendered by "
                 "'dvslam-world render --format euroc'");
  app.add_option("--odometry", opt.odometry,
                 "--world/--sequence motion source: wheel (the world's / odometry.csv), oxts (KITTI raw GPS/INS speed and yaw "
                 "rate as wheel odometry), visual (none: the frames' visual motion), none (constant velocity); default wheel, "
                 "visual for kitti:")
      ->check(CLI::IsMember({"wheel", "oxts", "visual", "none"}));
  app.add_option("--extrinsics", opt.extrinsics,
                 "kitti: the robot frame of the camera: ground (the road plane of frame 0) or calibration (the raw layout's "
                 "OXTS/IMU frame; the ground plane without it)")
      ->check(CLI::IsMember({"ground", "calibration"}));
  app.add_option("--odometry-dropout", opt.odometry_dropouts,
                 "A:B (s): withhold the wheel odometry in [A, B) (repeatable); with pipeline: {visual_fallback: true} the "
                 "visual motion bridges it");
  app.add_option("--laps", opt.laps, "--world: laps of the trajectory (0: the world's)")->check(CLI::Range(0, 1000));
  app.add_flag("--mono", opt.mono, "--world/--sequence: monocular (left image, inverse-depth landmarks, pixel observations)");
  app.add_option("--seconds", opt.seconds, "--world/--sequence: process only the first S seconds (0: all)")->check(CLI::NonNegativeNumber);
  app.add_option("--relocalize-trials", opt.relocalize_trials,
                 "--world: map two laps, save the map (OUT/map.dvslam), then N sessions without an initial pose at places "
                 "spread over the next lap: time and error of relocalization, localize RMSE over the next two laps, a "
                 "kidnap (OUT/metrics.json relocalization)")
      ->check(CLI::Range(1, 1000));
  app.add_option("--map-frames", opt.map_frames,
                 "--sequence kitti:DIR --relocalize-trials: map frames [0, M), relocalize the ones after (trials start at each)")
      ->check(CLI::Range(2, 1000000));
  app.add_option("--map-from", opt.map_from,
                 "--sequence kitti:DIR --relocalize-trials: the first mapped frame F (frames [F, F+M) mapped; F > 0: the "
                 "frames before F are relocalized, driving towards the mapped stretch)")
      ->check(CLI::Range(0, 1000000));
  app.add_flag("--no-moving-objects", opt.no_moving_objects, "--world: disable the world's moving objects");
  app.add_flag("--no-plots", opt.no_plots, "skip the PNG plots");
  app.add_option("--point-errors", opt.point_errors,
                 "--world: write FILE.csv with every stereo point's error against its true surface point and its covariance "
                 "(tools/sim/point_error_correlation.py turns it into the measurement inflation)");
  app.add_option("--log-level", opt.log_level, "trace|debug|info|warn|error");
  app.footer(
      "examples:\n"
      "  dvslam-sim --scenario paper --runs 50 --out out/sim/paper\n"
      "  dvslam-sim --scenario paper-mismatch --runs 50 --out out/sim/mismatch\n"
      "  dvslam-sim --scenario paper --seed 3 --export out/sim/export && dvslam-sim --from out/sim/export --out out/sim/from\n"
      "  dvslam-sim --dataset mrclam:../shared/data/mrclam/MRCLAM_Dataset6 --robot all --out out/sim/mrclam\n"
      "  dvslam-sim --world office_loop --filter ekf,asvsf --laps 2 --out out/sim/world\n"
      "  dvslam-sim --world office_loop --filter ekf --mono --out out/sim/world-mono\n"
      "  dvslam-sim --sequence kitti:../shared/data/kitti_odometry_06_first51 --filter all --out out/sim/kitti06\n"
      "  dvslam-sim --sequence kitti:../shared/data/kitti_raw_0005_stereo --odometry oxts --filter ekf --out out/sim/kitti0005\n"
      "  dvslam-world render --world office_loop --seconds 30 --out /tmp/seq && dvslam-sim --sequence /tmp/seq --filter ekf --out out/sim/seq\n"
      "  dvslam-sim --scenario paper --config tools/sim/configs/pinv_covariance.yaml --out out/sim/pinv-cov");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  try {
    return dvslam::tools::run_sim_app(opt);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "dvslam-sim: error: %s\n", e.what());
    return 2;
  }
}
