#pragma once
/// place_recognition: the keyframe database as a service (ALGORITHMS.md §9, thesis ch. 3.4). Every
/// FeatureFrame is queried against the older keyframes; a verified loop is published as a PlaceMatch
/// (query feature → old landmark correspondences) on rt/dvslam/place/match. Every `keyframe_every`-th
/// frame (or after `keyframe_travel_m` of odometry travel) becomes a keyframe. With a `state_dir`, the
/// database is kept by place::PlaceStore (store.hpp): every keyframe is appended to a journal, a new
/// snapshot is written every `snapshot_every` keyframes and on shutdown, and on start the newest valid
/// snapshot plus the journal's valid prefix are recovered (counters: database.loaded, journal.replayed,
/// journal.torn, snapshot.skipped.<kind>, ...).
#include <memory>
#include <optional>
#include <string>

#include "dvslam/core/config.hpp"
#include "dvslam/place/database.hpp"
#include "dvslam/place/store.hpp"
#include "dvslam/service/service.hpp"

namespace dvslam::place_recognition {

struct Options {
  std::string vocabulary;       ///< vocabulary file (dvslam-place train); relative to the config file
  std::string state_dir;        ///< folder of the snapshots + journal (empty: in memory only); relative to
                                ///< the run's state folder $DVSLAM_STATE_DIR (unset: in memory only)
  int snapshot_every{200};      ///< journal records (keyframes) between snapshots (0: only on shutdown)
  int keep_snapshots{2};        ///< snapshots kept (2: a fallback if the newest is damaged)
  bool journal_sync{true};      ///< fdatasync every journal record (power-loss safe)
  int keyframe_every{5};        ///< every n-th frame is a keyframe ...
  double keyframe_travel_m{0};  ///< ... or after this much odometry travel (m; 0 = off)
  bool query_every_frame{true}; ///< query all frames (false: keyframes only)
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
  void compact(service::Context& ctx, const char* why);
};

}  // namespace dvslam::place_recognition
