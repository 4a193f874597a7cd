#pragma once
/// Offline visual SLAM runs (issue #6): world → renderer → vision::StereoFrontend →
/// estimation::SlamPipeline → metrics, in one process, with exactly the inputs the distributed system
/// gets: odometry from sim::OdometrySimulator through estimation::OdometryIntegrator (the messages
/// odometry_bridge publishes), feature frames from the same front-end class the feature_frontend
/// service wraps, and the estimator service's SlamPipeline. One front-end feeds every selected filter
/// (one SlamPipeline each), so the filters see identical frames.
///
/// Sources: a built-in or YAML world rendered on the fly (OfflineOptions::world), a sequence
/// rendered to disk by `dvslam-world render --format euroc` (OfflineOptions::sequence: images,
/// odometry.csv, groundtruth.csv), or a real KITTI sequence (OfflineOptions::kitti: the odometry or
/// the raw layout, datasets/kitti.hpp; odometry from the raw layout's OXTS, or none: visual motion).
///
/// KITTI frames: C0 = the left camera of frame 0 (KITTI's world); the robot frame B is the raw
/// calibration's IMU frame, else the ground plane under the camera at frame 0 (vision/ground_plane.hpp),
/// else OfflineOptions::T_B_C; W = B at frame 0, so T_W_C0 = T_B_C and a planar estimate r_k becomes
/// the camera pose T_C0_Ck = T_B_C⁻¹ · T(r_k) · T_B_C.
///
/// Frames: W world (z up), B robot, poses planar (x, y, θ) in W (m, rad). Times: ns of the source
/// (the trajectory starts at t = 0).
///
/// Loop closure: a PlaceSource is called once per frame, after the filters processed it, with the
/// frame and the first filter's FrameResult; a match it returns is given to every pipeline through
/// SlamPipeline::add_place_match (the aliases act from the next frame on), exactly as the estimator
/// service applies a PlaceMatch message.
///
///   offline::OfflineOptions o;           // office_loop, two laps, filters {"ekf"}
///   o.filters = {"ekf", "asvsf"};
///   offline::OfflineRunner runner(o);
///   runner.set_place_source([&](const core::FeatureFrame& f, const estimation::FrameResult& r) {
///     return my_place_db.query_and_insert(f, r);   // std::optional<core::PlaceMatch>
///   });
///   auto result = runner.run();          // core::Result<OfflineResult>
///   offline::write_report(*result, "out/offline");
#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "dvslam/core/error.hpp"
#include "dvslam/core/messages.hpp"
#include "dvslam/core/pose2.hpp"
#include "dvslam/core/time.hpp"
#include "dvslam/estimation/filter.hpp"
#include "dvslam/estimation/odometry_integrator.hpp"
#include "dvslam/estimation/sequence.hpp"
#include "dvslam/estimation/slam_pipeline.hpp"
#include "dvslam/eval/metrics.hpp"
#include "dvslam/datasets/kitti.hpp"
#include "dvslam/eval/report.hpp"
#include "dvslam/eval/trajectory_metrics.hpp"
#include "dvslam/sim/odometry.hpp"
#include "dvslam/sim/renderer.hpp"
#include "dvslam/vision/frontend.hpp"
#include "dvslam/vision/ground_plane.hpp"

namespace dvslam::offline {

/// A loop-closure source: sees every frame (after the filters) and may return a verified match.
using PlaceSource =
    std::function<std::optional<core::PlaceMatch>(const core::FeatureFrame& frame, const estimation::FrameResult& result)>;

/// Builds a filter of `kind` for the pipeline (default: estimation::builtin_filters()).
using FilterFactory = std::function<std::unique_ptr<estimation::SlamFilter>(
    const std::string& kind, std::shared_ptr<const estimation::MeasurementModel> model)>;

struct OfflineOptions {
  /// Built-in world name or YAML path (ignored when `sequence` or `kitti` is set).
  std::string world{"office_loop"};
  /// A rendered EuRoC-layout sequence folder (dvslam-world render) instead of rendering.
  std::string sequence;
  /// A KITTI sequence folder (odometry layout: image_0/, image_1/, calib.txt, times.txt[, poses.txt];
  /// raw layout: image_00/data/, image_01/data/, timestamps, calib_*.txt, oxts/[, poses_cam0_from_oxts.txt]).
  std::string kitti;
  /// Where the motion between frames comes from: "wheel" (world: the simulated odometry; rendered
  /// sequence: odometry.csv), "oxts" (KITTI raw: OXTS speed and yaw rate as wheel odometry, with the
  /// errors of `oxts`), "visual" (no odometry: the frames' visual motion, slam_pipeline.hpp) or "none"
  /// (constant velocity). Empty: "wheel" for worlds and rendered sequences, "visual" for KITTI.
  std::string odometry_source;
  datasets::OxtsOdometryOptions oxts;
  /// Wheel odometry dropouts (s of the sequence clock, [begin, end)): its samples there are withheld.
  std::vector<std::pair<double, double>> odometry_dropouts;
  /// KITTI: the left camera in the robot frame (overrides the calibration / the ground plane).
  std::optional<core::Isometry3> T_B_C;
  /// KITTI without T_B_C: "ground" (the road plane of frame 0, x = the optical axis projected) or
  /// "calibration" (the raw layout's IMU frame; falls back to the ground plane without it).
  std::string extrinsics{"ground"};
  vision::GroundPlaneOptions ground;
  int laps{2};                          ///< world runs: laps of the trajectory (0: the world's)
  std::optional<bool> moving_objects;   ///< world runs: override the world's setting
  double seconds{0};                    ///< process only the first `seconds` s (0: everything)
  double start_seconds{0};              ///< skip frames before this time (odometry still integrated)
  /// Filters run side by side on the same frames ("odometry" = dead reckoning through the pipeline).
  std::vector<std::string> filters{"ekf"};
  /// Monocular: the left image only, features with rays (no stereo points), inverse-depth landmarks
  /// (§4.2) and pixel observations.
  bool mono{false};

  sim::RenderOptions render;          ///< world runs: pixel noise, blur (left/right set by the runner)
  std::optional<sim::OdometryOptions> odometry;  ///< world runs: default = the world's odometry model
  /// The integrator's assumed noise (twist covariance of the messages); default from the odometry model.
  std::optional<estimation::OdometryIntegratorOptions> integrator;
  vision::StereoFrontendOptions frontend = default_frontend_options();
  estimation::SlamPipelineOptions pipeline;
  /// Default: known ids (track ids) gated (front-end tracks carry a few wrong associations).
  estimation::FilterOptions filter;
  /// Empty: estimation::builtin_filters() with the library's options (SVSF / ASVSF: the covariance-weighted
  /// pseudo-inverse, the library default: with the Moore–Penrose H⁺ their visual runs drift).
  FilterFactory make_filter;
  /// Initial pose covariance (the pose itself is the ground truth at the first frame).
  Eigen::Matrix3d P0{Eigen::Vector3d(1e-6, 1e-6, 1e-8).asDiagonal()};
  /// Map error against the true surface points every this many frames (0: only at the end).
  int map_error_every{10};
  /// Ray-cast the true surface point of every new track's first observation (landmark truth, and the
  /// count of landmarks on moving objects). Off: no map metrics.
  bool landmark_truth{true};
  /// World runs: write every stereo point of a track with landmark truth to this CSV (t_ns, track,
  /// track_length, e = q − q_true in B (3), cov_B (xx, xy, xz, yy, yz, zz), the point q in B, its left pixel (u, v)) — the data behind the
  /// measurement model's temporal-correlation inflation (dvslam-sim --point-errors). Empty: off.
  std::string point_errors_csv;

  /// The front-end defaults of offline and live runs on rendered worlds (bounded map; see .cpp).
  static vision::StereoFrontendOptions default_frontend_options();
  /// The pipeline for a real road (KITTI; deploy/config/estimator_*_kitti*.yaml set the same): the
  /// planar state's unmodelled pitch and roll, SlamPipelineOptions::tilt_sigma_rad = 0.005 (0.3°: the
  /// stereo updates' mean NIS was 3.5 on KITTI 06 and 5.3 on 0005 against 0.9 on the planar rendered
  /// world, and 1.8 / 1.9 with it; the OXTS shows the car pitch and roll by ±1° over 0005); and a
  /// landmark drift of 1 instead of the rendered world's 8 (EKF with FEJ, ATE m / RPE %: 06 0.203 / 0.88
  /// without drift, 0.216 / 0.85 with 1, 0.171 / 0.90 with 8; 0005 0.792 / 5.89, 0.784 / 5.93,
  /// 0.987 / 6.41 — 8 loses to libviso2 on 0005; pose ANEES 06 17.9 / 15.9 / 10.2).
  static estimation::SlamPipelineOptions road_pipeline_options() {
    estimation::SlamPipelineOptions p;
    p.tilt_sigma_rad = 0.005;
    p.landmark_drift = 1.0;
    return p;
  }
};

/// What one filter did at one frame.
struct FrameRecord {
  core::TimeNs t_ns{0};
  std::uint64_t frame_index{0};
  core::Pose2 truth;
  core::Pose2 estimate;
  Eigen::Matrix3d P_rr{Eigen::Matrix3d::Zero()};
  double pose_covariance_trace{0};  ///< trace of P_rr (m², m², rad² summed)
  double filter_ms{0};              ///< SlamPipeline predict + update of this frame (wall, ms)
  std::size_t landmarks{0};         ///< in the filter after this frame
  int updates{0}, new_landmarks{0}, rejected{0};
  std::size_t candidates{0}, loop_observations{0};
  bool extrapolated{false};
  std::string motion;              ///< how the motion to this frame was predicted (FrameResult::motion)
  std::size_t motion_points{0};
  /// NEES (3 dof) of the visual motion's planar increment against the truth's, when both exist.
  double motion_nees{std::numeric_limits<double>::quiet_NaN()};
  double map_rmse{std::numeric_limits<double>::quiet_NaN()};  ///< m, when evaluated at this frame
  int map_matched{0};
};

/// What the front-end did at one frame (wall ms of this process).
struct FrontendRecord {
  core::TimeNs t_ns{0};
  double render_ms{0};  ///< world runs: rendering both images; sequence runs: reading them
  double frontend_ms{0};
  vision::FrontendTimings timings;
  std::size_t features{0}, points{0}, tracked{0}, dynamic{0};
  bool place_match{false};
  std::size_t place_aliases{0};  ///< aliases the match created in the first pipeline
};

struct FilterOutcome {
  std::string filter;
  std::vector<FrameRecord> frames;
  std::vector<estimation::LandmarkEstimate> final_map;
  estimation::PipelineCounters counters;
  /// The run in eval's terms (one RunStep per frame) with its errors and metrics (common/eval).
  estimation::RunResult run;
  eval::ErrorSeries errors;
  eval::RunMetrics metrics;
  std::size_t landmarks_on_moving_objects{0};  ///< final-map landmarks whose truth is a moving object
  /// KITTI: the left camera's pose T_C0_Ck at every input frame (KITTI's trajectory format; a frame
  /// that could not be processed keeps the previous pose), and the KITTI metrics when there is truth.
  std::vector<core::Isometry3> camera_poses;
  std::optional<eval::TrajectoryMetrics> trajectory;
};

struct OfflineResult {
  std::string source;    ///< "world:office_loop" or "sequence:<dir>"
  std::string scenario;  ///< the metrics' scenario name, e.g. "world-office_loop-stereo"
  bool mono{false};
  /// Ground truth (every frame), start pose and true landmark points (by landmark id) in eval's terms.
  estimation::Sequence truth;
  std::vector<FrontendRecord> frontend;
  std::vector<FilterOutcome> filters;
  std::size_t place_matches{0};
  double wall_s{0};
  // KITTI runs.
  bool kitti{false};
  std::string odometry;               ///< the motion source used (OfflineOptions::odometry resolved)
  core::Isometry3 T_B_C{core::Isometry3::Identity()};
  std::string extrinsics;             ///< where T_B_C came from
  std::size_t input_frames{0};        ///< frames of the source in the time window
  std::size_t frames_skipped{0};      ///< unreadable images (counted, not processed)
  std::vector<std::string> skipped;   ///< why, one line each
  std::vector<core::Isometry3> truth_camera;  ///< T_C0_Ck of every input frame (empty without truth)
};

/// Per-frame observer (tests, tools): everything known at the end of a frame.
struct FrameContext {
  const core::FeatureFrame& frame;
  const sim::StereoFrame* images;  ///< world runs only (nullptr for sequences)
  core::Pose2 truth;
  const std::vector<estimation::FrameResult>& results;  ///< per filter, in OfflineOptions::filters order
  const std::vector<std::unique_ptr<estimation::SlamPipeline>>& pipelines;
};

class OfflineRunner {
 public:
  /// Throws std::invalid_argument / core::ConfigError for bad options (unknown world or filter).
  explicit OfflineRunner(OfflineOptions options);
  ~OfflineRunner();

  void set_place_source(PlaceSource source) { place_ = std::move(source); }
  void set_frame_observer(std::function<void(const FrameContext&)> observer) { observer_ = std::move(observer); }
  /// Called once at the end with the pipelines as they finished (e.g. to save the map of a filter).
  void set_finish_observer(std::function<void(const std::vector<std::unique_ptr<estimation::SlamPipeline>>&)> observer) {
    finish_observer_ = std::move(observer);
  }
  /// Called with every odometry message as the pipelines receive it (the first is the one they start at).
  void set_odometry_observer(std::function<void(const core::Odometry&)> observer) { odometry_observer_ = std::move(observer); }
  /// Called with (frames done, frames total) after every frame.
  void set_progress(std::function<void(std::size_t, std::size_t)> progress) { progress_ = std::move(progress); }

  /// Runs the whole source. Errors: "io"/"layout"/"parse" for an unreadable sequence, "frontend" when
  /// the front-end rejects a frame.
  core::Result<OfflineResult> run();

  const OfflineOptions& options() const { return opt_; }

 private:
  OfflineOptions opt_;
  PlaceSource place_;
  std::function<void(const FrameContext&)> observer_;
  std::function<void(const core::Odometry&)> odometry_observer_;
  std::function<void(const std::vector<std::unique_ptr<estimation::SlamPipeline>>&)> finish_observer_;
  std::function<void(std::size_t, std::size_t)> progress_;
};

struct ReportOptions {
  bool plots{true};
  std::string title;  ///< default: the scenario
};

/// Writes DIR/metrics.json (one row per filter, the paper scenario's format plus extras: landmarks,
/// filter ms median / at the end, front-end ms median, ...), comparison.md, trajectory.csv,
/// frames.csv (per filter and frame: pose, truth, covariance trace, filter ms, landmarks) and the
/// plots trajectory.png and rmse.png. KITTI runs also write DIR/trajectory_<filter>.txt (KITTI's
/// format) and, with ground truth, the KITTI metrics in each row (ate_rmse_m, ate_se3_rmse_m,
/// rpe_trans_pct, rpe_rot_deg_m, final_err_pct, ms_per_frame_p50) and kitti_top.png / kitti_error.png.
core::Status write_report(const OfflineResult& result, const std::string& dir, const ReportOptions& options = {});

/// The metrics.json rows (what write_report writes), for tools that print them.
std::vector<eval::FilterSummary> summaries(const OfflineResult& result);

}  // namespace dvslam::offline
