#pragma once
/// estimator: one SLAM filter (ekf | eif | seif | svsf | asvsf | odometry) over the live streams —
/// odometry, features, place matches — through estimation::SlamPipeline. Several instances run side
/// by side on the same streams, each publishing under its own name: rt/dvslam/<instance>/pose
/// (PoseWithCovarianceStamped per frame), /map (LandmarkArray every `map_every` frames) and
/// /diagnostics (NIS, diag Ψ, timings, per frame).
#include <memory>
#include <string>
#include <vector>

#include "dvslam/core/config.hpp"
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
