#pragma once
/// estimator: one SLAM filter (ekf | eif | seif | svsf | asvsf | odometry) over the live streams —
/// odometry, features, place matches — through estimation::SlamPipeline. Several instances run side
/// by side on the same streams, each publishing under its own name: rt/dvslam/<instance>/pose
/// (PoseWithCovarianceStamped per frame), /map (LandmarkArray every `map_every` frames) and
/// /diagnostics (NIS, diag Ψ, timings, per frame).
///
/// Persistence (DESIGN.md "Persistence and restart"): with a checkpoint directory (`checkpoint.dir`, or
/// $DVSLAM_STATE_DIR that dvslam-launch sets to <out>/state), the estimator writes
/// `<dir>/<instance>-<seq>.ckpt` every `checkpoint.every_s` seconds in the background and once more on
/// shutdown, and on start resumes from the newest usable one (corrupt or foreign files are skipped,
/// logged and counted as checkpoint.skipped.<kind>). A resumed estimator continues from the checkpoint's
/// odometry cursor: the first odometry sample it receives carries the whole dead-reckoned motion since,
/// so a crash loses no motion; the map (filter + archived landmarks + descriptors) is the checkpoint's.
#include <array>
#include <deque>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "dvslam/core/config.hpp"
#include "dvslam/core/messages.hpp"
#include "dvslam/core/pose2.hpp"
#include "dvslam/estimation/filter.hpp"
#include "dvslam/estimation/pipeline_assembly.hpp"
#include "dvslam/estimation/slam_pipeline.hpp"
#include "dvslam/service/service.hpp"
#include "dvslam/transport/topics.hpp"

namespace dvslam::estimator {

struct CheckpointOptions {
  std::string dir;      ///< "" = $DVSLAM_STATE_DIR if set, else no checkpoints
  double every_s{5.0};  ///< seconds between background checkpoints (wall clock); each is a few MB, fsync-ed
  int keep{3};          ///< rotated files kept
  bool resume{true};    ///< resume from the newest usable checkpoint on start
  void load(core::ConfigNode& n);
};

struct Options {
  std::string filter{"ekf"};
  std::string instance;                       ///< topic name part (default: the filter kind)
  std::vector<double> initial_pose{0, 0, 0};  ///< x, y (m), θ (rad)
  std::vector<double> initial_sigma{1e-3, 1e-3, 1e-3};
  bool initial_pose_from_ground_truth{false};  ///< start at the first rt/dvslam/ground_truth/pose
  int map_every{10};                           ///< frames between map publications (0: never)
  bool use_place_matches{true};
  /// The feature frames it consumes (a reference instance fed by its own front-end: that one's topic).
  std::string features_topic{transport::topics::kFeatures};
  estimation::FilterOptions common;          ///< child `common`
  estimation::SlamPipelineOptions pipeline;  ///< child `pipeline`
  CheckpointOptions checkpoint;              ///< child `checkpoint`

  void load(core::ConfigNode& n);
};

/// Detects a checkpoint that belongs to another odometry stream (e.g. an old state directory reused
/// after the robot's drivers restarted their clock): after a resume, odometry stamped more than
/// `tolerance_ns` before the checkpoint's cursor is behind it; `limit` such samples, with none newer,
/// over at least `window_ns` of the caller's clock (wall time) mean the stream restarted and the
/// checkpoint must be abandoned. The window tells it from the replay of the odometry writer's history
/// (the replay reader of a resumed estimator): that burst of older samples arrives within
/// milliseconds and is followed by samples at and beyond the cursor.
/// Mirrors the pipeline's counters (map policy, motion sources) onto the status counters as deltas.
class PipelineCounterMirror {
 public:
  explicit PipelineCounterMirror(const estimation::PipelineCounters& start);
  void mirror(const estimation::PipelineCounters& now, transport::ServiceCounters& counters);

 private:
  std::array<std::uint64_t, 9> seen_{};
};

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
  void add_ground_truth(core::TimeNs stamp_ns, const core::Pose2& pose);
  /// Ground truth at t: interpolated between the two samples around it, or the nearest one within
  /// `tolerance_ns`; nullopt outside the history.
  std::optional<core::Pose2> at(core::TimeNs t, core::TimeNs tolerance_ns = 60'000'000) const;
  /// Index of the first sample in `odometry` (stamp order) that the history covers.
  std::optional<std::size_t> anchor(const std::deque<core::Odometry>& odometry) const;
  /// Stamp of the oldest sample held (0 when empty).
  core::TimeNs first_stamp() const { return history_.empty() ? 0 : history_.front().first; }

 private:
  std::deque<std::pair<core::TimeNs, core::Pose2>> history_;  ///< stamp order, bounded
};

class Estimator final : public service::Service {
 public:
  /// `filter_section` is the config node of the filter's own options (child `filter_options`).
  Estimator(const Options& opt, core::ConfigNode& filter_section, service::Context& ctx);
  int run(service::Context& ctx) override;

 private:
  /// A pipeline of this estimator's filter for `camera` (monocular) or none (stereo).
  std::unique_ptr<estimation::SlamPipeline> make_pipeline(const std::optional<estimation::MonoCamera>& camera) const;
  /// Monocular: waits for the first feature frame and builds the pipelines with its camera (the
  /// front-end's rectified left camera and mounting); false when stopped first.
  bool build_mono_pipelines(service::Context& ctx);

  Options opt_;
  std::string filter_yaml_;  ///< the filter_options section, to build the filter again (monocular)
  std::optional<estimation::MonoCamera> camera_;  ///< monocular: the camera of the first frame
  std::unique_ptr<estimation::SlamPipeline> pipeline_;
  std::unique_ptr<estimation::SlamPipeline> spare_;  ///< a fresh pipeline, if a resumed state proves stale
  std::string checkpoint_dir_;                       ///< resolved; empty = no checkpoints
};

}  // namespace dvslam::estimator
