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
#include "dvslam/runtime/estimator_session.hpp"
#include "dvslam/runtime/localization_session.hpp"
#include "dvslam/runtime/map_extension.hpp"
#include "dvslam/service/service.hpp"
#include "dvslam/transport/topics.hpp"

namespace dvslam::checkpoint {
class AsyncWriter;
}

namespace dvslam::estimator {

struct CheckpointOptions {
  std::string dir;      ///< "" = $DVSLAM_STATE_DIR if set, else no checkpoints
  double every_s{5.0};  ///< seconds between background checkpoints (wall clock); each is a few MB, fsync-ed
  int keep{3};          ///< rotated files kept
  bool resume{true};    ///< resume from the newest usable checkpoint on start
  void load(core::ConfigNode& n);
};

/// The map file: written at shutdown and on request (SIGUSR2 to the estimator: `kill -USR2 <pid>`;
/// checkpoint/map_file.hpp; `dvslam-map info` reads it), or loaded at start to localize in it.
struct MapSaveOptions {
  bool save_on_exit{false};     ///< write the map when the estimator stops
  std::string file;             ///< "" = <checkpoint folder>/<instance>.map (no folder: not written, said so)
  std::string frame_id{"map"};  ///< the name of the frame the landmarks are in
  /// A map file to start in (issue 20): the estimator begins without an initial pose, relocalizes in
  /// the map (descriptor matching + stereo PnP) and tracks in its frame. A file that cannot be read
  /// (missing, corrupt, truncated, foreign, newer version) is logged with the reason and counted
  /// (map.load_failed.<kind>), and the estimator maps from scratch instead.
  std::string load;
  /// `localize`: the map is held fixed (a pose-only filter: bounded cost, no growth; no checkpoints, no
  /// map written). `extend`: a mapping session that starts in the map (relocalized, the map in its
  /// archive, its landmarks re-associated as they come into view: runtime/map_extension.hpp) and adds
  /// to it; the map it writes (save_on_exit, on request) is the next session's.
  std::string mode{"localize"};
  void load_options(core::ConfigNode& n);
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
  MapSaveOptions map;                        ///< child `map`

  void load(core::ConfigNode& n);
};

class Estimator final : public service::Service {
 public:
  /// `filter_section` is the config node of the filter's own options (child `filter_options`).
  Estimator(const Options& opt, core::ConfigNode& filter_section, service::Context& ctx);
  int run(service::Context& ctx) override;

 private:
  /// A pipeline of this estimator's filter for `camera` (monocular) or none (stereo).
  std::unique_ptr<estimation::SlamPipeline> make_pipeline(const std::optional<estimation::MonoCamera>& camera) const;
  /// Monocular: waits for the first feature frame and takes its camera (the front-end's rectified
  /// left camera and mounting); false when stopped first.
  bool wait_for_camera(service::Context& ctx);
  runtime::SessionOptions session_options() const;
  std::unique_ptr<checkpoint::AsyncWriter> checkpoint_writer(service::Context& ctx) const;
  /// Writes the map to map.file or <state dir>/<instance>.map (`when`: "at shutdown", "on request").
  void save_map(const estimation::SlamPipeline& pipeline, service::Context& ctx, const char* when) const;
  /// `map.load`: the map to start in, or nullopt (not set, or unusable: said and counted).
  std::optional<checkpoint::SlamMap> load_map(service::Context& ctx) const;
  /// `map: {load, mode: localize}`: the localization loop.
  int run_localize(service::Context& ctx, std::shared_ptr<const localization::LocalizationMap> map);

  Options opt_;
  std::string filter_yaml_;  ///< the filter_options section, to build the filter again (monocular)
  std::optional<estimation::MonoCamera> camera_;  ///< monocular: the camera of the first frame
  std::string checkpoint_dir_;                       ///< resolved; empty = no checkpoints
};

}  // namespace dvslam::estimator
