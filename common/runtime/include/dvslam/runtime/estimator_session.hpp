#pragma once
/// The estimator service's logic, without DDS (DESIGN.md "Services": thin services): one SLAM
/// pipeline fed message by message — where it starts (configured pose, or the ground truth at the
/// first odometry sample it covers), resuming from a checkpoint and abandoning a stale one, the frame
/// bookkeeping (frames lost in transit, refused, replayed or before the start), and the messages of
/// each result (pose, diagnostics, map every `map_every` frames) and the checkpoints that are due.
/// The service (services/estimator) only subscribes, feeds this and publishes what a step returns;
/// the tests drive it directly.
#include <array>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <spdlog/logger.h>

#include "dvslam/checkpoint/checkpoint.hpp"
#include "dvslam/core/counters.hpp"
#include "dvslam/core/messages.hpp"
#include "dvslam/core/pose2.hpp"
#include "dvslam/core/pose_history.hpp"
#include "dvslam/estimation/pipeline_assembly.hpp"
#include "dvslam/estimation/slam_pipeline.hpp"

namespace dvslam::runtime {

/// Mirrors the pipeline's counters (map policy, motion sources) onto the status counters as deltas.
class PipelineCounterMirror {
 public:
  explicit PipelineCounterMirror(const estimation::PipelineCounters& start);
  void mirror(const estimation::PipelineCounters& now, core::ServiceCounters& counters);

 private:
  std::array<std::uint64_t, 10> seen_{};  ///< one per mirrored counter (pipeline_counts in the .cpp)
};

/// Detects a checkpoint that belongs to another odometry stream (e.g. an old state directory reused
/// after the robot's drivers restarted their clock): after a resume, odometry stamped more than
/// `tolerance_ns` before the checkpoint's cursor is behind it; `limit` such samples, with none newer,
/// over at least `window_ns` of the caller's clock (wall time) mean the stream restarted and the
/// checkpoint must be abandoned. The window tells it from the replay of the odometry writer's history
/// (the replay reader of a resumed estimator): that burst of older samples arrives within
/// milliseconds and is followed by samples at and beyond the cursor.
class ResumeGuard {
 public:
  ResumeGuard() = default;
  ResumeGuard(core::TimeNs cursor_stamp_ns, int limit = 50, core::TimeNs tolerance_ns = 2'000'000'000,
              core::TimeNs window_ns = 3'000'000'000)
      : active_(true), cursor_(cursor_stamp_ns), limit_(limit), tolerance_(tolerance_ns), window_(window_ns) {}
  /// Feed each odometry stamp received after the resume with the time it was received; true once the
  /// checkpoint is judged stale.
  bool stale(core::TimeNs odometry_stamp_ns, core::TimeNs now_ns);
  bool active() const { return active_; }

 private:
  bool active_{false};
  core::TimeNs cursor_{0};
  int limit_{50};
  core::TimeNs tolerance_{0};
  core::TimeNs window_{0};
  int behind_{0};
  core::TimeNs first_behind_ns_{0};
};

/// Starting at the ground truth (evaluation convention) without losing motion: the ground-truth and
/// odometry streams start at different times, so the anchor is the first odometry sample whose stamp
/// the ground-truth history covers; the initial pose is the ground truth interpolated at that stamp.
class GroundTruthStart {
 public:
  void add_ground_truth(core::TimeNs stamp_ns, const core::Pose2& pose) { history_.add(stamp_ns, pose); }  ///< out of order: ignored
  /// Ground truth at t: interpolated between the two samples around it, or the nearest one within
  /// 60 ms; nullopt outside the history.
  std::optional<core::Pose2> at(core::TimeNs t) const { return history_.at(t); }
  /// Index of the first sample in `odometry` (stamp order) that the history covers.
  std::optional<std::size_t> anchor(const std::deque<core::Odometry>& odometry) const;
  /// Stamp of the oldest sample held (0 when empty).
  core::TimeNs first_stamp() const { return history_.oldest().value_or(0); }

 private:
  static core::PoseHistoryOptions options(core::TimeNs tolerance_ns) {
    core::PoseHistoryOptions o;
    o.capacity = 600;
    o.nearest_ns = tolerance_ns;
    o.wrap_heading = true;
    return o;
  }
  core::PoseHistory history_{options(60'000'000)};  ///< interpolated, the nearest sample within 60 ms outside it
};

class MapExtension;

struct SessionOptions {
  std::string instance{"ekf"};  ///< names the messages (filter field) and the checkpoints
  core::Pose2 initial_pose;
  Eigen::Matrix3d initial_covariance{Eigen::Matrix3d::Identity() * 1e-6};
  bool initial_pose_from_ground_truth{false};  ///< start at the ground truth (add_ground_truth)
  int map_every{10};                           ///< frames between map messages (0: never)
  /// Background checkpoints every this many seconds of the caller's clock (0: none; finish() still
  /// gives the final one through checkpoint()).
  double checkpoint_every_s{0.0};
  estimation::SlamPipelineOptions::ObservationKind observation{estimation::SlamPipelineOptions::ObservationKind::kStereoPoint};
  std::optional<estimation::MonoCamera> camera;  ///< monocular: the camera frames must come from
  /// map mode extend: start without a pose in this map and add to it (map_extension.hpp); a resumed
  /// checkpoint (the same session restarted) carries the map already and continues.
  std::shared_ptr<MapExtension> extend;
  double extend_inflation{4.0};  ///< the relocalized pose's covariance is multiplied by this
};

/// What a step asks the service to publish (poses and diagnostics pairwise, in order) and to write.
struct SessionOutput {
  std::vector<core::PoseWithCovarianceStamped> poses;
  std::vector<core::EstimatorDiagnostics> diagnostics;
  std::vector<core::LandmarkArray> maps;
  std::optional<checkpoint::Checkpoint> checkpoint;  ///< due now (for the background writer)
};

class EstimatorSession {
 public:
  using PipelineFactory = std::function<std::unique_ptr<estimation::SlamPipeline>()>;
  /// `make` builds a fresh pipeline (the first one, and again when a resumed state proves unusable).
  EstimatorSession(SessionOptions opt, PipelineFactory make, core::ServiceCounters& counters, std::shared_ptr<spdlog::logger> log,
                   core::TimeNs now_ns);

  /// Resumes from the newest usable checkpoint of `instance` in `checkpoint_dir` ("" = none), else
  /// starts fresh; true when resumed. Skipped files are counted checkpoint.skipped.<kind>.
  bool start(const std::string& checkpoint_dir);

  /// Inputs, consumed by the next step (in arrival order).
  void add_odometry(core::Odometry odometry) { odometry_in_.push_back(std::move(odometry)); }
  void add_place_match(core::PlaceMatch match) { matches_in_.push_back(std::move(match)); }
  void add_ground_truth(core::TimeNs stamp_ns, const core::Pose2& pose) { ground_truth_.add_ground_truth(stamp_ns, pose); }

  /// One turn: the inputs added since the last step, then `frame` (if any) or a poll of the queued
  /// frames at `now_ns` (the caller's steady clock).
  SessionOutput step(std::optional<core::FeatureFrame> frame, core::TimeNs now_ns);
  /// The end of the stream: every queued frame processed now.
  SessionOutput finish();
  /// The checkpoint of the current state (with the odometry cursor and descriptors).
  checkpoint::Checkpoint checkpoint() const;
  /// The closing line: frames, landmarks, the pipeline's counters.
  void log_summary() const;

  const estimation::SlamPipeline& pipeline() const { return *pipeline_; }
  bool resumed() const { return resumed_; }
  std::uint64_t frames() const { return frames_; }

 private:
  void start_fresh();
  /// Counts frames lost in transit and refuses frames of another kind or camera; false = not used.
  bool accept(const core::FeatureFrame& frame);
  /// Before the start: holds the odometry until the ground truth covers one of its stamps (or, without
  /// wheel odometry, starts at the ground truth of the frame).
  void start_at_ground_truth(std::deque<core::Odometry>& odometry, const core::FeatureFrame* frame);
  /// map mode extend, before the start: holds the odometry (bounded) and starts at the first frame that
  /// relocalizes in the map (with the map in the archive); false while not started.
  bool start_in_map(std::deque<core::Odometry>& odometry, const std::optional<core::FeatureFrame>& frame);
  /// Before the start: the frame is held (bounded; what falls out is counted dropped.before_start).
  void hold_before_start(core::FeatureFrame frame);
  /// The held frames and `frame`, less those before the start (counted) or already processed before a
  /// resume (counted replay.already_processed).
  std::deque<core::FeatureFrame> frames_to_process(std::optional<core::FeatureFrame> frame);
  /// After a resume: true (and the state started over) when the odometry restarted behind the checkpoint.
  bool abandon_if_stale(std::deque<core::Odometry>& odometry, core::TimeNs now_ns);
  void emit(const estimation::FrameResult& r, SessionOutput& out);
  /// The diagnostics' tracking state of a mapping session (tracking / lost; counted on a change).
  void track_status(const estimation::FrameResult& r, core::EstimatorDiagnostics& d);
  core::LandmarkArray map_message(const core::Header& h) const;

  SessionOptions opt_;
  PipelineFactory make_;
  core::ServiceCounters& counters_;
  std::shared_ptr<spdlog::logger> log_;
  std::unique_ptr<estimation::SlamPipeline> pipeline_;
  std::optional<PipelineCounterMirror> map_counts_;
  GroundTruthStart ground_truth_;
  ResumeGuard guard_;
  bool resumed_{false};
  std::deque<core::Odometry> odometry_in_;
  std::deque<core::PlaceMatch> matches_in_;
  std::deque<core::Odometry> pre_start_;  ///< odometry received before the ground-truth start
  std::deque<core::FeatureFrame> held_;    ///< frames received before the ground-truth start
  std::uint64_t frames_{0};
  std::uint64_t odometry_received_{0};
  std::uint64_t odometry_received_at_resume_{0};
  core::TimeNs start_stamp_{0};
  std::uint64_t dropped_no_odometry_{0};
  std::uint64_t refused_{0};  ///< frames of the wrong observation kind or camera
  std::uint64_t relocalize_failures_{0};
  std::string relocalized_reason_;  ///< extend: set at the start in the map, reported by the next diagnostics
  std::optional<std::uint64_t> last_frame_index_;
  core::TimeNs last_checkpoint_ns_{0};
  std::uint64_t frames_at_checkpoint_{0};
  int blind_frames_{0}, blind_run_{0};  ///< consecutive frames without a usable observation
  bool was_lost_{false};
};

/// The diagnostics message of one result (NaN padding of 2-D observations' Ψ dropped).
core::EstimatorDiagnostics diagnostics_message(const estimation::FrameResult& r, const std::string& instance, std::size_t landmarks);

}  // namespace dvslam::runtime
