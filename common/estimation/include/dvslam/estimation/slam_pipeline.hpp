#pragma once
/// The visual SLAM pipeline around one filter: what the estimator service does, usable in-process
/// by offline tools and tests with the same calls.
///
/// - Odometry (nav_msgs/Odometry from odometry_bridge: a dead-reckoned pose with a time stamp) is
///   turned into controls by differencing consecutive dead-reckoned poses (§2): u = (Δx/T, Δθ/T) over
///   T = t_k − t_k−1 in the previous sample's frame. A lost sample therefore loses no motion — the next
///   one's difference contains it — and a frame is predicted exactly to its stamp by splitting the
///   odometry interval that contains it.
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
#include <cstdint>
#include <deque>
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <unordered_map>
#include <unordered_set>
#include <vector>

#include "dvslam/core/config.hpp"
#include "dvslam/core/messages.hpp"
#include "dvslam/estimation/filter.hpp"
#include "dvslam/estimation/landmark_descriptors.hpp"
#include "dvslam/estimation/visual_motion.hpp"

namespace dvslam::estimation {

struct SlamPipelineOptions {
  /// How long (ns of the caller's clock, usually wall time) a frame may wait for odometry covering its
  /// stamp before it is processed with the last velocity extrapolated.
  core::TimeNs max_odometry_wait_ns{300'000'000};
  /// Extrapolate at most this far beyond the last odometry sample (ns of data time); a frame further
  /// ahead keeps waiting for odometry (a dropped link, a restarted estimator) and is dropped (counted
  /// frames_dropped_no_odometry) after `max_frame_wait_ns` of the caller's clock.
  core::TimeNs max_extrapolation_ns{500'000'000};
  core::TimeNs max_frame_wait_ns{10'000'000'000};
  /// Floor on the variances of v and ω taken from the odometry twist covariance (m²/s², rad²/s²).
  double min_sigma_v{0.01};
  double min_sigma_w{0.01};
  /// Scale applied to the odometry twist covariance (≥ 1 makes the filter trust odometry less).
  double odometry_noise_scale{1.0};
  /// A new track becomes a landmark once it has been seen in this many frames.
  std::uint32_t min_track_length{2};
  /// At most this many observations per frame: known landmarks first, then new ones (longest tracks).
  std::size_t max_observations{60};
  /// At most this many new landmarks per frame.
  std::size_t max_new_landmarks{20};
  /// Ignore features labelled dynamic by the front-end (§8).
  bool skip_dynamic{true};
  /// Ignore points beyond this range (m, in the robot frame).
  double max_range_m{15.0};
  /// Multiply the front-end's point covariances by this (model mismatch margin) and add a floor (m²).
  double measurement_cov_scale{1.0};
  double measurement_cov_floor{1e-6};
  /// A track's stereo point is not a fixed point plus white noise: its error wanders (the keypoint
  /// slides over the surface, the disparity of a patch changes with the view). Measured on office_loop
  /// (dvslam-sim --point-errors + tools/sim/point_error_correlation.py): the errors' autocorrelation is
  /// 0.91 at one frame and 0.64 at ten, their structure function grows by ~0.23 × cov_B a frame. The
  /// landmark is therefore the track's (wandering) point, with a random walk of
  /// `landmark_drift` × R a frame (R of its observation, in W) added before each update: the filter
  /// no longer takes 60 frames of one track for 60 independent measurements. 0 = off.
  /// The default 8 is chosen by the pose NEES, not by the points' fit alone: the fit (R × 0.05, q 0.25)
  /// makes the updates' NIS honest (1.75 of 3) but leaves the pose ANEES at 89 — the errors shared by
  /// all tracks (not modelled) still count; two laps of office_loop, EKF: q 0 / 1 / 2 / 4 / 8 give
  /// ANEES 98 / 12.3 / 7.0 / 3.4 / 2.1 and position RMSE 0.063 / 0.073 / 0.070 / 0.057 / 0.048 m.
  /// Stereo points only (a monocular pixel's landmark keeps its inverse-depth model).
  double landmark_drift{8.0};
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
  /// Active window (§6 [choice]) for filters that support it (EKF, SVSF, ASVSF): once the state holds
  /// more than this many landmarks, those not observed for `archive_unseen_frames` frames leave the
  /// filter (exact marginalization) but stay in the map; a re-observation or a place match brings
  /// them back. 0 = no window. SEIF keeps every landmark (its cost per step does not grow with the map) unless
  /// SeifOptions::archiving is set (the deployments: memory bounded on repeated routes).
  std::size_t max_active_landmarks{150};
  std::uint32_t archive_unseen_frames{10};
  /// Duplicate landmarks on a revisited route (§6 [choice]): a landmark that leaves the window is fused
  /// with an archived one of the same kind (XYZ points) when they are the same point — closer than
  /// `merge_radius_m` and within the χ²(3) gate `merge_chi2` of their difference under Σ_a + Σ_b. The
  /// older id survives (keyframes and aliases refer to it; aliases of the other are redirected) with
  /// the estimate of smaller covariance trace and the summed observation count. The filter's state is
  /// not touched (archived landmarks are already marginalized out), so the map grows with the places
  /// seen rather than with the laps driven. 0 = off.
  double merge_radius_m{0.1};
  double merge_chi2{11.34};
  /// Map-point culling (as ORB-SLAM's): a landmark that leaves the window after fewer than this many
  /// observations (initialization included) and fuses with no archived one is dropped, not archived —
  /// a point seen in a frame or two, from one place, is no map point a revisit can use. Its
  /// information stays in the filter (it was marginalized exactly). 0 = keep all.
  std::uint32_t archive_min_observations{3};
  /// An archived landmark observed again by its own live track (it left the window while its track
  /// went on unused beyond max_observations): `restart` (default) initializes it again from this
  /// observation, as a new landmark of the same id; `reinsert` (the former behaviour) puts its archived
  /// mean and marginal covariance back uncorrelated with the pose, which counts the information it
  /// shares with the pose twice (every earlier observation of it updated both) and made the EKF's
  /// pose covariance stop growing (two laps of office_loop: 133 reinsertions, pose NEES 693).
  /// Place-match (loop closure) returns are reinserted in both modes.
  enum class SameTrackReturn { kRestart, kReinsert };
  SameTrackReturn same_track_return{SameTrackReturn::kRestart};
  /// A landmark reinserted from the archive (a place match's old landmark, or reinsert above) comes back
  /// with its archived marginal covariance plus `reinsert_inflation` × R of the returning observation
  /// (in W): the archived estimate is of the old track's point, the new track sees the same surface
  /// through another keypoint (their offset: twice the stationary variance of a track's wandering
  /// error, 2 × 2.2 R measured on office_loop), and its correlation with the pose was dropped when it
  /// was archived. 0 = the archived covariance as it is (the former behaviour). Measured with loop
  /// closures (dvslam-place eval --laps 2, EKF, pose NEES / RMSE): 0 73.2 / 0.0196 m, 4 58.2 / 0.0199 m,
  /// 32 41.7 / 0.0203 m; with reinsert_intersection 35.3 / 0.0205 m and 28.9 / 0.0205 m (4, the default).
  double reinsert_inflation{4.0};
  /// Landmarks reinserted together (one frame's returns, typically a loop closure's) were archived with
  /// their marginals only: the errors they share (the poses they were initialized from) are no longer
  /// known. Covariance intersection of the N estimates with unknown correlation: each comes back with
  /// its covariance × N (weights 1/N), so N anchors count once, not N times. It does not reach the
  /// errors shared with the landmarks that came back in earlier frames (open: keep the archived
  /// landmarks' joint covariance, Schmidt "consider" states).
  bool reinsert_intersection{true};
  /// reinsert_intersection counts the reinsertions of this many frames (this one included): a loop
  /// closure brings old landmarks back over many frames, and they share the errors of the old poses.
  /// Measured with loop closures (dvslam-place eval --laps 2, EKF, pose NEES / RMSE): window 1 28.9 /
  /// 0.0205 m, 100 2.50 / 0.0214 m (the default; 99.9 % of the frames inside the 95 % interval);
  /// without loop closures 1.94 / 0.047 m. (Restarting instead a match to a landmark updated < 300
  /// frames ago gave 22.1 with window 1 but nothing with 100, and kept small loops from closing: removed.)
  std::uint32_t reinsert_window_frames{100};
  /// An alias (a place match's track → old landmark) is forgotten once its track has not been seen for
  /// this many frames: the front-end does not resume a lost track, so the table stays at the size of
  /// the live tracks instead of every track ever matched.
  std::uint32_t alias_unseen_frames{30};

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

  void load(core::ConfigNode& n);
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

/// Counters of the pipeline (mirrored on the status topic by the service).
struct PipelineCounters {
  std::uint64_t frames{0}, odometry{0}, odometry_out_of_order{0}, odometry_gaps{0}, extrapolated{0};
  std::uint64_t frames_out_of_order{0}, place_matches{0}, aliases{0};
  std::uint64_t archived{0}, reactivated{0}, merged{0}, culled{0}, aliases_expired{0};
  std::uint64_t restarted{0};  ///< archived landmarks re-initialized from their own track (same_track_return)
  std::uint64_t frames_dropped_no_odometry{0};  ///< beyond the odometry too long, or inside an odometry gap
  std::uint64_t visual_motion{0};         ///< frames predicted by the visual motion
  std::uint64_t visual_motion_failed{0};  ///< ... whose visual motion failed (constant velocity used)
  std::uint64_t visual_fallback{0};       ///< frames the wheel odometry did not cover (visual_fallback)
  std::uint64_t constant_velocity{0};     ///< frames predicted at constant velocity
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
  void add_odometry(const core::Odometry& odom);
  /// Queue a frame; `now_ns` is the caller's clock for the odometry wait. Returns the frames that
  /// could be processed (in stamp order).
  std::vector<FrameResult> add_frame(core::FeatureFrame frame, core::TimeNs now_ns);
  /// Process queued frames that are ready or waited too long.
  std::vector<FrameResult> poll(core::TimeNs now_ns);
  /// Process every queued frame now (end of a run), extrapolating where needed.
  std::vector<FrameResult> flush();
  /// Register a verified place match (track ids → old landmark ids); returns the new aliases.
  std::size_t add_place_match(const core::PlaceMatch& match);

  const SlamFilter& filter() const { return *filter_; }
  SlamFilter& filter() { return *filter_; }
  const PipelineCounters& counters() const { return counters_; }
  const SlamPipelineOptions& options() const { return opt_; }
  std::size_t queued_frames() const { return frames_.size(); }
  /// Landmark id that a track's observations update (the track id itself unless aliased).
  std::uint64_t landmark_of(std::uint64_t track_id) const;
  /// The whole map: the landmarks in the filter and the archived ones (§6: never dropped).
  std::vector<LandmarkEstimate> map() const;
  std::size_t archived_landmarks() const { return archive_.size(); }
  /// One descriptor per landmark (the first a frame offered while it was in the filter): for the map
  /// output and the checkpoints. Not part of State (a checkpoint stores them in their own section).
  const LandmarkDescriptors& descriptors() const { return descriptors_; }
  LandmarkDescriptors& descriptors() { return descriptors_; }
  /// Stamp of the last odometry sample consumed (0 before any).
  core::TimeNs last_odometry_stamp() const { return odom_cursor_ ? odom_cursor_->stamp_ns : 0; }

  /// Pipeline state (not the filter's) for checkpoints.
  struct State {
    bool initialized{false};
    bool has_cursor{false};
    core::TimeNs cursor_stamp_ns{0};
    core::Pose2 cursor_pose;  ///< dead-reckoned odometry pose at the cursor (odom frame)
    double last_v{0}, last_w{0};
    core::TimeNs last_frame_stamp_ns{kNoFrame};
    std::vector<std::pair<std::uint64_t, std::uint64_t>> aliases;        ///< track → landmark
    std::vector<std::pair<std::uint64_t, std::uint32_t>> pending_tracks;  ///< track → frames seen
    std::vector<LandmarkEstimate> archive;                                ///< landmarks outside the window
    std::vector<std::pair<std::uint64_t, std::uint64_t>> last_seen;        ///< landmark → frame counter
    double nominal_dt{0};
    std::uint64_t frames{0};  ///< frame counter: the clock of last_seen (active-window policy)
    Eigen::Matrix2d last_M{Eigen::Matrix2d::Identity() * 1e-4};  ///< last odometry (v, ω) covariance (extrapolation)
  };
  State state() const;
  void restore(const State& s);

 private:
  struct OdomSample {
    core::TimeNs stamp_ns;
    core::Pose2 pose;  ///< dead-reckoned, odom frame
    Eigen::Matrix2d M;
  };
  bool ready(const core::FeatureFrame& f) const;
  /// True if t falls inside an odometry gap (consecutive samples > 3 nominal periods apart).
  bool in_odometry_gap(core::TimeNs t) const;
  FrameResult process(const core::FeatureFrame& f, bool extrapolate);
  void predict_to(core::TimeNs t, bool extrapolate, bool& extrapolated);
  /// Predict over [last frame, f] by the visual motion (or constant velocity); sets r.motion.
  void predict_visual(const core::FeatureFrame& f, FrameResult& r);
  /// Apply (v, ω[, vy]) over T in `n` Euler sub-steps with the total covariance of one step of M (var_vy).
  void apply_control(double v, double w, double T, const Eigen::Matrix2d& M, int n, double vy = 0.0, double var_vy = 0.0);
  /// Whether the wheel odometry covers [last frame, f] (visual_fallback: otherwise visual motion).
  bool wheel_covers(const core::FeatureFrame& f) const;
  /// After a visual step at t: re-anchor the wheel odometry at t if its samples bracket t.
  void reanchor_wheel(core::TimeNs t);
  /// Keep this frame's stereo points for the next visual motion; forget tracks that ended.
  void remember_points(const core::FeatureFrame& f);
  std::vector<Observation> observations(const core::FeatureFrame& f, std::size_t& candidates, std::size_t& loops);
  /// Bring an archived landmark back into the filter; false if it is not archived or cannot be.
  /// `scale` multiplies its archived covariance (reinsert_intersection).
  bool reactivate(std::uint64_t id, double scale = 1.0);
  /// Landmark random walk since each observed landmark's last update (landmark_drift).
  void apply_landmark_drift(const std::vector<Observation>& obs);
  /// Apply the active-window policy after an update.
  void manage_window(const UpdateReport& report);
  /// Archive `est` (it has left the filter), fused with an archived duplicate if there is one.
  void archive(const LandmarkEstimate& est);
  /// Forget aliases whose track was not seen for alias_unseen_frames.
  void expire_aliases();

  std::unique_ptr<SlamFilter> filter_;
  SlamPipelineOptions opt_;
  bool initialized_{false};
  std::optional<OdomSample> odom_cursor_;   ///< where the filter's prediction stands in odometry
  core::TimeNs last_sample_ns_{0};          ///< stamp of the last real sample consumed (not a split point)
  std::deque<OdomSample> odom_;             ///< received, not yet consumed (sorted)
  double last_v_{0}, last_w_{0};
  double nominal_dt_{0};  ///< typical odometry interval (s), learned from the stream
  Eigen::Matrix2d last_M_{Eigen::Matrix2d::Identity() * 1e-4};
  struct Pending {
    core::FeatureFrame frame;
    core::TimeNs queued_ns;
  };
  std::deque<Pending> frames_;
  core::TimeNs last_frame_stamp_ns_{kNoFrame};  ///< kNoFrame before the first frame (a frame may be stamped 0)
  std::map<std::uint64_t, std::uint64_t> alias_;     ///< track id → landmark id
  std::unordered_map<std::uint64_t, std::uint64_t> alias_seen_;  ///< track id → frame counter (not checkpointed)
  std::map<std::uint64_t, std::uint32_t> pending_;   ///< track id → frames seen, before it is a landmark
  std::map<std::uint64_t, LandmarkEstimate> archive_;     ///< landmark id → estimate when archived
  std::unordered_map<std::uint64_t, std::uint64_t> last_seen_;  ///< landmark id → frame counter
  std::unordered_set<std::uint64_t> returned_;  ///< landmarks reinserted from the archive this frame
  std::deque<std::pair<std::uint64_t, std::size_t>> recent_returns_;  ///< (frame, reinsertions) of the last reinsert_window_frames
  PipelineCounters counters_;
  LandmarkDescriptors descriptors_;
  std::function<std::size_t(SlamFilter&)> convert_landmarks_;  ///< monocular: inverse depth → XYZ (§4.2), if it applies
  // Visual motion.
  std::unordered_map<std::uint64_t, MotionPoint> prev_points_;  ///< track id → point of the last frame
  std::unordered_set<std::uint64_t> used_tracks_;  ///< tracks whose measurements a filter update used
  core::Isometry3 last_motion_{core::Isometry3::Identity()};  ///< last visual T_prev_curr (initial guess)
  double last_motion_dt_{0};
  double last_vy_{0};  ///< lateral velocity of the last visual motion (m/s)
  core::Pose2 last_frame_pose_;  ///< the filter's pose after the last frame (constant velocity)
  bool wheel_anchored_{true};  ///< false after a visual_fallback step until the odometry re-anchors
};

}  // namespace dvslam::estimation
