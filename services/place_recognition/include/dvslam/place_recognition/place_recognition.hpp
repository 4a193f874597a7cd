#pragma once
/// place_recognition: the keyframe database as a service (ALGORITHMS.md §9, thesis ch. 3.4). Every
/// FeatureFrame is queried against the older keyframes; a verified loop is published as a PlaceMatch
/// (query feature → old landmark correspondences) on rt/dvslam/place/match. Every `keyframe_every`-th
/// frame (or after `keyframe_travel_m` of odometry travel) is a keyframe candidate; it is added unless
/// a verified match since the previous candidate says the place is already in the database
/// (`skip_revisit_keyframes`). With a `state_dir`, the
/// database is kept by place::PlaceStore (store.hpp): every keyframe is appended (fdatasync'd) to a
/// journal; once the journal holds max(snapshot_every, snapshot_growth × snapshot) keyframes a new
/// snapshot is written incrementally, `compaction_step` keyframes per loop iteration, so frames keep
/// being served; on start the newest valid snapshot plus the journal's valid prefix are recovered
/// (counters: database.loaded, journal.replayed, journal.torn, snapshot.skipped.<kind>, ...). No
/// snapshot on shutdown by default: the journal is complete and replays as fast as a snapshot loads,
/// while rewriting a large database (≈ 0.36 MB per keyframe) could outlast the supervisor's stop timeout.
#include <chrono>
#include <memory>
#include <optional>
#include <string>

#include "dvslam/core/config.hpp"
#include "dvslam/place/database.hpp"
#include "dvslam/place/store.hpp"
#include "dvslam/runtime/keyframe_policy.hpp"
#include "dvslam/service/service.hpp"

namespace dvslam::place_recognition {

struct Options {
  std::string vocabulary;       ///< vocabulary file (dvslam-place train); relative to the config file
  std::string state_dir;        ///< folder of the snapshots + journal (empty: in memory only); relative to
                                ///< the run's state folder $DVSLAM_STATE_DIR (unset: in memory only)
  int snapshot_every{200};      ///< journal records (keyframes) before a new snapshot (0: never) ...
  double snapshot_growth{1.0};  ///< ... and at least this fraction of the current snapshot's keyframes
  int compaction_step{4};       ///< keyframes written into a running snapshot per loop iteration
  int keep_snapshots{2};        ///< snapshots kept (2: a fallback if the newest is damaged)
  bool journal_sync{true};      ///< fdatasync every journal record (power-loss safe)
  bool snapshot_on_shutdown{false};  ///< write (or finish) a snapshot on shutdown
  int keyframe_every{5};        ///< every n-th frame is a keyframe ...
  double keyframe_travel_m{0};  ///< ... or after this much odometry travel (m; 0 = off)
  bool query_every_frame{true}; ///< query all frames (false: keyframes only)
  /// Memory management on repeated routes: a keyframe candidate is not added when a query since the
  /// previous candidate (this frame's included) verified a match, i.e. the robot is at a place the
  /// database already holds (counted keyframes.skipped_revisit; PlaceDatabase::skip_keyframe). The
  /// database then grows with the area covered, not with the time spent in it. false: every
  /// candidate is added (keyframes per lap, ≈ 0.4 MB each).
  bool skip_revisit_keyframes{true};
  place::PlaceDatabaseOptions db;  ///< child `database_options`

  void load(core::ConfigNode& n);
};

class PlaceRecognition final : public service::Service {
 public:
  PlaceRecognition(const Options& opt, service::Context& ctx);
  int run(service::Context& ctx) override;

 private:
  Options opt_;
  std::shared_ptr<const place::Vocabulary> vocabulary_;
  std::unique_ptr<place::PlaceDatabase> db_;
  std::optional<place::PlaceStore> store_;
  /// Recover the database from state_dir (throws std::runtime_error if the folder is unusable).
  void recover(service::Context& ctx);
  /// Start a snapshot when the store wants one, and write `compaction_step` keyframes of a running one
  /// (`finish`: start one in any case and write all of it).
  void compaction_work(service::Context& ctx, bool finish);
  std::chrono::steady_clock::time_point compaction_t0_;
};

}  // namespace dvslam::place_recognition
