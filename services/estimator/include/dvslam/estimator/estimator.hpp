#pragma once
/// estimator: one SLAM filter (ekf | eif | seif | svsf | asvsf | odometry) over the live streams —
/// odometry, features, place matches — through estimation::SlamPipeline. Several instances run side
/// by side on the same streams, each publishing under its own name: rt/dvslam/<instance>/pose
/// (PoseWithCovarianceStamped per frame), /map (LandmarkArray every `map_every` frames) and
/// /diagnostics (NIS, diag Ψ, timings, per frame).
#include <deque>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "dvslam/core/config.hpp"
#include "dvslam/core/messages.hpp"
#include "dvslam/core/pose2.hpp"
#include "dvslam/estimation/filter.hpp"
#include "dvslam/estimation/slam_pipeline.hpp"
#include "dvslam/service/service.hpp"

namespace dvslam::estimator {

struct Options {
  std::string filter{"ekf"};
  std::string instance;  ///< topic name part (default: the filter kind)
  std::vector<double> initial_pose{0, 0, 0};         ///< x, y (m), θ (rad)
  std::vector<double> initial_sigma{1e-3, 1e-3, 1e-3};
  bool initial_pose_from_ground_truth{false};        ///< start at the first rt/dvslam/ground_truth/pose
  int map_every{10};                                 ///< frames between map publications (0: never)
  bool use_place_matches{true};
  estimation::FilterOptions common;                  ///< child `common`
  estimation::SlamPipelineOptions pipeline;          ///< child `pipeline`

  void load(core::ConfigNode& n);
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

 private:
  std::deque<std::pair<core::TimeNs, core::Pose2>> history_;  ///< stamp order, bounded
};

class Estimator final : public service::Service {
 public:
  /// `filter_section` is the config node of the filter's own options (child `filter_options`).
  Estimator(const Options& opt, core::ConfigNode& filter_section, service::Context& ctx);
  int run(service::Context& ctx) override;

 private:
  Options opt_;
  std::unique_ptr<estimation::SlamPipeline> pipeline_;
};

}  // namespace dvslam::estimator
