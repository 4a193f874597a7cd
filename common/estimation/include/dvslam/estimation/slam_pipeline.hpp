#pragma once
/// The visual SLAM pipeline around one filter: what the estimator service does, usable in-process
/// by offline tools and tests with the same calls.
///
/// - Odometry (nav_msgs/Odometry from odometry_bridge: a dead-reckoned pose with a time stamp) is
///   turned into controls by differencing consecutive dead-reckoned poses (§2; OdometryControls,
///   odometry_controls.hpp).
/// - A frame (dvslam_msgs/FeatureFrame) is processed once odometry reaches its stamp (or, after
///   `max_odometry_wait_ns` of waiting, by extrapolating the last velocity); its stereo points become
///   §3.1 observations, identified by the front-end's track ids (through the loop-closure aliases).
/// - Without wheel odometry (`odometry: visual`) the motion between two frames is the visual motion
///   of visual_motion.hpp, estimated from the stereo points of tracks this filter never updates with
///   (so no measurement counts twice); if it fails, or with `odometry: none`, a constant-velocity
///   prediction (the last velocity, with a random-walk covariance). With wheel odometry and
///   `visual_fallback`, a frame the odometry does not cover (a dropout, a gap) is predicted by the
///   visual motion, and the odometry is re-anchored when it returns.
/// - A place match (dvslam_msgs/PlaceMatch) makes the matched new tracks observations of the old
///   landmarks they re-observe (thesis ch. 3.4): an ordinary update, which is what collapses the
///   uncertainty at a loop closure.
/// - The landmarks beside the filter — active window, archive, merged duplicates, culling, aliases,
///   descriptors — are its LandmarkMap (landmark_map.hpp).
#include <cstdint>
#include <deque>
#include <functional>
#include <limits>
#include <memory>
#include <optional>
#include <unordered_map>
#include <unordered_set>
#include <vector>

#include "dvslam/core/config.hpp"
#include "dvslam/core/messages.hpp"
#include "dvslam/estimation/filter.hpp"
#include "dvslam/estimation/landmark_descriptors.hpp"
#include "dvslam/estimation/landmark_map.hpp"
#include "dvslam/estimation/odometry_controls.hpp"
#include "dvslam/estimation/pipeline_counters.hpp"
#include "dvslam/estimation/visual_motion.hpp"

namespace dvslam::estimation {

/// The pipeline's options. Those of its parts are their own structs, OdometryControlOptions
/// (odometry_controls.hpp) and LandmarkMapOptions (landmark_map.hpp), from which it derives: their
/// fields are set as the pipeline's (`o.max_active_landmarks`), each part is built from its slice, and
/// load() reads them all from the one YAML section.
struct SlamPipelineOptions : OdometryControlOptions, LandmarkMapOptions {
  /// How long (ns of the caller's clock, usually wall time) a frame may wait for odometry covering its
  /// stamp before it is processed with the last velocity extrapolated.
  core::TimeNs max_odometry_wait_ns{300'000'000};
  /// Extrapolate at most this far beyond the last odometry sample (ns of data time); a frame further
  /// ahead keeps waiting for odometry (a dropped link, a restarted estimator) and is dropped (counted
  /// frames_dropped_no_odometry) after `max_frame_wait_ns` of the caller's clock.
  core::TimeNs max_extrapolation_ns{500'000'000};
  core::TimeNs max_frame_wait_ns{10'000'000'000};
  /// Ignore features labelled dynamic by the front-end (§8).
  bool skip_dynamic{true};
  /// Ignore points beyond this range (m, in the robot frame).
  double max_range_m{15.0};
  /// Multiply the front-end's point covariances by this (model mismatch margin) and add a floor (m²).
  double measurement_cov_scale{1.0};
  double measurement_cov_floor{1e-6};
  /// The planar state's blind spot on a real road (§1, 2.5D model): the body pitches and rolls by up to
  /// a degree or two (camber, bumps, braking) about the plane of frame 0, which moves a point p of B by
  /// δ × p. With σ_tilt (rad) per axis, R += σ_tilt² (a aᵀ + b bᵀ), a = e_x × p (roll), b = e_y × p
  /// (pitch). 0 = off (the rendered worlds are planar).
  double tilt_sigma_rad{0.0};
  /// What a feature becomes (YAML `observation: stereo_point | mono_pixel`): its stereo point in B (§3.1,
  /// features without a point are skipped), or its rectified left pixel (u, v) for the monocular
  /// models of §4.2 (inverse_depth_model.hpp; the filter must have been built with one).
  enum class ObservationKind { kStereoPoint, kMonoPixel };
  ObservationKind observation{ObservationKind::kStereoPoint};
  /// Monocular: σ of a pixel observation (px), R = σ² I.
  double pixel_sigma{1.0};
  /// Monocular: after each frame, convert inverse-depth landmarks whose linearity index is below the
  /// model's threshold to XYZ (§4.2; covariance-form filters with an InverseDepthModel only).
  bool convert_inverse_depth{true};

  /// The motion between frames (YAML `odometry: wheel | visual | none`): wheel odometry messages
  /// (add_odometry), the frames' own visual motion (visual_motion.hpp), or constant velocity.
  enum class OdometrySource { kWheel, kVisual, kNone };
  OdometrySource odometry{OdometrySource::kWheel};
  /// Wheel odometry: a frame it does not cover after max_odometry_wait (a dropout), or that falls into
  /// an odometry gap, is predicted by the visual motion instead of being extrapolated or dropped; the
  /// odometry is re-anchored at the first frame it covers again.
  bool visual_fallback{false};
  VisualMotionOptions visual;  ///< YAML `visual: {...}`
  /// Constant-velocity prediction (odometry: none, and when the visual motion fails): the last
  /// velocity, with velocity noise of σ_v (m/s) and σ_ω (rad/s) over each frame interval.
  double constant_velocity_sigma_v{1.0};
  double constant_velocity_sigma_w{0.2};
  /// Sub-steps of a visual / constant-velocity prediction over one frame interval (the Euler form
  /// follows the arc; the control covariance is scaled so that the interval's total stays the same).
  int visual_substeps{8};

  static inline const core::EnumNames<ObservationKind> kObservationNames{{"stereo_point", ObservationKind::kStereoPoint},
                                                                         {"mono_pixel", ObservationKind::kMonoPixel}};
  static inline const core::EnumNames<OdometrySource> kOdometryNames{
      {"wheel", OdometrySource::kWheel}, {"visual", OdometrySource::kVisual}, {"none", OdometrySource::kNone}};
  /// One YAML section: the pipeline's own keys, the odometry controls' and the landmark map's.
  template <class V>
  void fields(V& v) {
    v.seconds("max_odometry_wait_s", max_odometry_wait_ns, core::Range{0, 60});
    v.seconds("max_extrapolation_s", max_extrapolation_ns, core::Range{0, 60});
    v.seconds("max_frame_wait_s", max_frame_wait_ns, core::Range{0, 600});
    OdometryControlOptions::fields(v);
    LandmarkMapOptions::fields(v);
    v("skip_dynamic", skip_dynamic);
    v("max_range_m", max_range_m, core::Range{0, 1e6, false, true});
    v("measurement_cov_scale", measurement_cov_scale, core::Range{0.01, 1e6});
    v("measurement_cov_floor", measurement_cov_floor, core::Range{0, 100});
    v("tilt_sigma_rad", tilt_sigma_rad, core::Range{0, 0.5});
    v("observation", observation, kObservationNames);
    v("pixel_sigma", pixel_sigma, core::Range{0, 1000, true});
    v("convert_inverse_depth", convert_inverse_depth);
    v("odometry", odometry, kOdometryNames);
    v("visual_fallback", visual_fallback);
    v.child("visual", visual);
    v("constant_velocity_sigma_v", constant_velocity_sigma_v, core::Range{0, 100, true});
    v("constant_velocity_sigma_w", constant_velocity_sigma_w, core::Range{0, 100, true});
    v("visual_substeps", visual_substeps, core::Range{1, 1000});
  }
  void load(core::ConfigNode& n) { core::load_options(n, *this); }
  void validate() const { core::check_options(*this, "pipeline"); }
};

/// What processing one frame produced.
struct FrameResult {
  core::TimeNs stamp_ns{0};
  std::uint64_t frame_index{0};
  core::TimeNs capture_wall_ns{0};
  core::TimeNs features_wall_ns{0};  ///< the frame's processed_wall_ns (front-end publish time)
  core::Pose2 pose;
  Eigen::Matrix3d P_rr{Eigen::Matrix3d::Zero()};
  UpdateReport report;
  double step_time_us{0};        ///< predict + update time of this frame (µs)
  bool extrapolated{false};      ///< odometry did not reach the stamp: last velocity extrapolated
  /// How the motion to this frame was predicted: "wheel", "visual", "constant_velocity" or "none"
  /// (the first frame of a visual run).
  const char* motion{"wheel"};
  std::size_t motion_points{0};  ///< visual: inliers of the visual motion
  /// visual: the planar increment (Δx, Δy, Δθ) of the visual motion over the frame interval (in the
  /// previous robot frame) and its covariance — for checking the prior's consistency (NEES) offline.
  std::optional<core::Pose2> motion_delta;
  Eigen::Matrix3d motion_covariance{Eigen::Matrix3d::Zero()};
  std::size_t candidates{0};     ///< usable features before the per-frame limits
  std::size_t loop_observations{0};  ///< observations of re-associated (place-match) landmarks
  std::size_t converted{0};          ///< monocular: inverse-depth landmarks converted to XYZ (§4.2)
};

class SlamPipeline {
 public:
  static constexpr core::TimeNs kNoFrame = std::numeric_limits<core::TimeNs>::min();
  SlamPipeline(std::unique_ptr<SlamFilter> filter, SlamPipelineOptions options = {});

  /// Start at r0 (world frame) with covariance P0. The first odometry sample received afterwards
  /// anchors the odometry frame (no motion is assumed before it).
  void initialize(const core::Pose2& r0, const Eigen::Matrix3d& P0);
  bool initialized() const { return initialized_; }

  /// Add an odometry sample. Samples older than the last consumed one are ignored (counted).
  void add_odometry(const core::Odometry& odom) { odometry_.add_odometry(odom, counters_); }
  /// Queue a frame; `now_ns` is the caller's clock for the odometry wait. Returns the frames that
  /// could be processed (in stamp order).
  std::vector<FrameResult> add_frame(core::FeatureFrame frame, core::TimeNs now_ns);
  /// Process queued frames that are ready or waited too long.
  std::vector<FrameResult> poll(core::TimeNs now_ns);
  /// Process every queued frame now (end of a run), extrapolating where needed.
  std::vector<FrameResult> flush();
  /// Register a verified place match (track ids → old landmark ids); returns the new aliases.
  std::size_t add_place_match(const core::PlaceMatch& match) { return map_.add_place_match(*filter_, match, counters_); }

  const SlamFilter& filter() const { return *filter_; }
  SlamFilter& filter() { return *filter_; }
  const PipelineCounters& counters() const { return counters_; }
  const SlamPipelineOptions& options() const { return opt_; }
  std::size_t queued_frames() const { return frames_.size(); }
  /// Landmark id that a track's observations update (the track id itself unless aliased).
  std::uint64_t landmark_of(std::uint64_t track_id) const { return map_.landmark_of(track_id); }
  /// The whole map: the landmarks in the filter and the archived ones (§6: never dropped).
  std::vector<LandmarkEstimate> map() const { return map_.map(*filter_); }
  std::size_t archived_landmarks() const { return map_.archived_landmarks(); }
  /// One descriptor per landmark (the first a frame offered while it was in the filter): for the map
  /// output and the checkpoints. Not part of State (a checkpoint stores them in their own section).
  const LandmarkDescriptors& descriptors() const { return map_.descriptors(); }
  LandmarkDescriptors& descriptors() { return map_.descriptors(); }
  /// Stamp of the last odometry sample consumed (0 before any).
  core::TimeNs last_odometry_stamp() const { return odometry_.last_odometry_stamp(); }

  /// Pipeline state (not the filter's) for checkpoints: the odometry cursor (OdometryControls::State:
  /// has_cursor, cursor_stamp_ns, cursor_pose, last_v, last_w, nominal_dt, last_M), the map's
  /// bookkeeping (LandmarkMap::State: aliases, pending_tracks, archive, last_seen) and these.
  struct State : OdometryControls::State, LandmarkMap::State {
    bool initialized{false};
    core::TimeNs last_frame_stamp_ns{kNoFrame};
    std::uint64_t frames{0};  ///< frame counter: the clock of last_seen (active-window policy)
  };
  State state() const;
  void restore(const State& s);

 private:
  bool ready(const core::FeatureFrame& f) const;
  FrameResult process(const core::FeatureFrame& f, bool extrapolate);
  /// Predict the filter to t by the odometry's controls (OdometryControls::controls_to).
  void predict_to(core::TimeNs t, bool extrapolate, bool& extrapolated);
  /// Predict over [last frame, f] by the visual motion (or constant velocity); sets r.motion.
  void predict_visual(const core::FeatureFrame& f, FrameResult& r);
  /// Apply (v, ω[, vy]) over T in `n` Euler sub-steps with the total covariance of one step of M (var_vy).
  void apply_control(double v, double w, double T, const Eigen::Matrix2d& M, int n, double vy = 0.0, double var_vy = 0.0);
  /// Keep this frame's stereo points for the next visual motion; forget tracks that ended.
  void remember_points(const core::FeatureFrame& f);
  std::vector<Observation> observations(const core::FeatureFrame& f, std::size_t& candidates, std::size_t& loops);

  std::unique_ptr<SlamFilter> filter_;
  SlamPipelineOptions opt_;
  OdometryControls odometry_;  ///< odometry → controls (its options: the OdometryControlOptions of opt_)
  LandmarkMap map_;            ///< window, archive, aliases, descriptors (its options: the LandmarkMapOptions of opt_)
  bool initialized_{false};
  struct Pending {
    core::FeatureFrame frame;
    core::TimeNs queued_ns;
  };
  std::deque<Pending> frames_;
  core::TimeNs last_frame_stamp_ns_{kNoFrame};  ///< kNoFrame before the first frame (a frame may be stamped 0)
  PipelineCounters counters_;
  std::function<std::size_t(SlamFilter&)> convert_landmarks_;  ///< monocular: inverse depth → XYZ (§4.2), if it applies
  // Visual motion.
  std::unordered_map<std::uint64_t, MotionPoint> prev_points_;  ///< track id → point of the last frame
  std::unordered_set<std::uint64_t> used_tracks_;  ///< tracks whose measurements a filter update used
  core::Isometry3 last_motion_{core::Isometry3::Identity()};  ///< last visual T_prev_curr (initial guess)
  double last_motion_dt_{0};
  double last_vy_{0};  ///< lateral velocity of the last visual motion (m/s)
  core::Pose2 last_frame_pose_;  ///< the filter's pose after the last frame (constant velocity)
};

}  // namespace dvslam::estimation
