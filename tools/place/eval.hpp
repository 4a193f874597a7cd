#pragma once
// dvslam-place eval: place recognition on a rendered world, judged against the renderer's ground truth
// (precision, recall, query time against the database size), and loop closure in the SLAM pipeline
// (loop_closure.hpp: the same frames through estimation::SlamPipeline with and without the matches).
//
// A revisit (issue #7): a query frame whose true pose is within `revisit_distance_m` and
// `revisit_yaw_rad` of the true pose of an earlier keyframe that the database may report (old enough by
// the database's own gaps). A reported match is correct when the matched keyframe's true pose is within
// the same bounds of the query's; precision = correct / reported, recall = revisit queries with a correct
// match / revisit queries.
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "dvslam/core/error.hpp"
#include "dvslam/core/messages.hpp"
#include "dvslam/core/pose2.hpp"
#include "dvslam/place/database.hpp"
#include "loop_closure.hpp"
#include "world_frames.hpp"

namespace dvslam::place::tool {

struct RevisitOptions {
  double distance_m{1.0};
  double yaw_rad{30.0 * M_PI / 180.0};
};

/// One query's record.
struct QueryRecord {
  std::size_t frame{0};
  double t_s{0};
  std::size_t database_size{0};
  double query_ms{0};      ///< wall time (steady clock)
  double query_cpu_ms{0};  ///< CPU time of the querying thread (excludes preemption on a loaded machine)
  double quantize_ms{0}, score_ms{0}, verify_ms{0};  ///< QueryResult's stage times
  std::string outcome;
  bool revisit{false};  ///< ground truth: an eligible keyframe within the revisit bounds
  bool reported{false};
  bool correct{false};              ///< reported and the keyframe is within the bounds
  std::uint64_t keyframe_index{0};  ///< of the reported match
  double match_distance_m{0};       ///< true distance between query and matched keyframe
  double match_yaw_rad{0};
  std::uint32_t inliers{0};
  core::Pose2 truth;        ///< of the query
  core::Pose2 match_truth;  ///< of the matched keyframe
};

/// The place-recognition half of the evaluation, one frame at a time (so it can run as the loop-closure
/// hook of the offline SLAM runner): query the database, judge the answer against the ground truth,
/// add the frame as a keyframe every `keyframe_every` frames.
class PlaceEvaluator {
 public:
  /// `skip_revisit`: the place_recognition service's memory management — a keyframe candidate is
  /// skipped (PlaceDatabase::skip_keyframe) when a query since the previous candidate verified a match.
  PlaceEvaluator(std::shared_ptr<const Vocabulary> vocabulary, PlaceDatabaseOptions db_options, int keyframe_every,
                 RevisitOptions revisit = {}, bool skip_revisit = false);

  /// `truth`: ground-truth T_W_B; `estimate`: the pose given to the database (odometry / filter), if any;
  /// `landmark_ids`: the estimator's landmark per feature for the keyframe (empty: track ids).
  /// Returns the verified match, if any.
  std::optional<core::PlaceMatch> on_frame(const core::FeatureFrame& frame, const core::Pose2& truth,
                                           const std::optional<core::Pose2>& estimate = std::nullopt,
                                           const std::vector<std::uint64_t>& landmark_ids = {});

  const std::vector<QueryRecord>& records() const { return records_; }
  const PlaceDatabase& database() const { return db_; }
  PlaceDatabase& database() { return db_; }
  /// precision, recall, counts, outcomes, query time p50/p99 overall and per database-size bin.
  nlohmann::json summary() const;

 private:
  struct KeyframeTruth {
    core::Pose2 pose;
    core::TimeNs stamp_ns;
    double path_length;
    std::size_t seq;  // keyframe candidates before it (the database's keyframe-gap clock)
  };
  bool within(const core::Pose2& a, const core::Pose2& b) const;

  PlaceDatabase db_;
  int keyframe_every_;
  bool skip_revisit_{false};
  bool matched_since_candidate_{false};
  RevisitOptions revisit_;
  std::vector<KeyframeTruth> kf_truth_;  // per database entry
  std::size_t frames_{0};
  std::size_t candidates_{0};  // keyframe candidates, added or skipped
  double path_length_{0};
  std::optional<core::Pose2> last_truth_;
  std::vector<QueryRecord> records_;
};

struct EvalOptions {
  WorldFrameOptions frames;  ///< world, rate, laps, moving objects, front-end options
  std::string vocabulary;    ///< vocabulary file (required)
  std::string config;        ///< YAML file with the database options (PlaceDatabaseOptions keys), optional
  int keyframe_every{1};     ///< every n-th frame becomes a keyframe (every frame is queried)
  bool skip_revisit_keyframes{false};  ///< the service's policy: no keyframe at an already known place
  RevisitOptions revisit;
  std::string figures_dir;  ///< PNG figures (empty: none)
  std::string records_csv;  ///< per-query records (empty: none)
  bool slam{true};          ///< also run the SLAM pipelines with and without loop closure
  LoopClosureOptions loop_closure;
  double odometry_noise_scale{1.0};  ///< multiplies the world's odometry sigma_v, sigma_w (worse wheels)
  std::string slam_csv;              ///< per-frame records of the SLAM runs (empty: none)
};

/// The database options of the evaluation before --config: the library defaults plus a 10 m travel gap
/// and the revisit bounds on the verified relative pose (max_match_distance_m 1, max_match_yaw_rad 30°).
PlaceDatabaseOptions eval_database_options();

/// Place recognition over the rendered world: every frame queried, judged, timed; with `slam`, the SLAM
/// pipelines with and without the verified matches on the same frames. Progress on stderr.
core::Result<nlohmann::json> run_place_eval(const EvalOptions& o);

/// Per-query records as CSV.
core::Status write_records_csv(const std::string& path, const std::vector<QueryRecord>& records);

/// Planar distance and absolute yaw difference.
double planar_distance(const core::Pose2& a, const core::Pose2& b);
double yaw_difference(const core::Pose2& a, const core::Pose2& b);

}  // namespace dvslam::place::tool
