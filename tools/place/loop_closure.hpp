#pragma once
// dvslam-place eval, second half: the SLAM pipeline with and without loop closure on the same frames.
//
// For every filter kind, two estimation::SlamPipeline instances (the estimator service's pipeline, with
// its bounded active window) are fed the same odometry messages (estimation::OdometryIntegrator, what
// odometry_bridge publishes) and the same front-end frames; only the "loop closure" one is also given
// the verified place matches (PlaceDatabase), which alias the new tracks to the old landmarks they
// re-observe (thesis ch. 3.4), so its re-observations are ordinary updates of those landmarks.
//
// Reported per run: position RMSE (m) over the whole run and over each lap, final position error, the
// pose covariance trace tr(P_rr) (m², m², rad²) and the position part tr(P_xy) over time, at the end,
// and around the first loop closure.
#include <Eigen/Core>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "dvslam/core/error.hpp"
#include "dvslam/core/messages.hpp"
#include "dvslam/core/pose2.hpp"
#include "dvslam/estimation/filter.hpp"
#include "dvslam/estimation/odometry_integrator.hpp"
#include "dvslam/estimation/slam_pipeline.hpp"
#include "dvslam/sim/odometry.hpp"

namespace dvslam::place::tool {

struct LoopClosureOptions {
  std::vector<std::string> filters{"ekf"};  ///< estimation::builtin_filters() kinds, each run with and without
  estimation::SlamPipelineOptions pipeline;
  estimation::FilterOptions filter;
  /// Start covariance of the robot pose (the pipelines start at the true start pose).
  Eigen::Matrix3d P0{Eigen::Vector3d(1e-6, 1e-6, 1e-8).asDiagonal()};
  /// Assumed odometry noise of the integrator's messages (m/s, rad/s); ≤ 0: the odometry model's sigmas.
  double sigma_v{0}, sigma_w{0};
  /// An estimator service config (deploy/config/estimator_<inst>.yaml): its estimator.common,
  /// estimator.pipeline and estimator.filter_options sections are applied to every filter run, on top
  /// of the options above; empty: library defaults. Lets the offline comparison run exactly the
  /// deployed filters (e.g. the ASVSF's pinv: covariance, gamma 0.8).
  std::string estimator_config;
};

/// One processed frame of one run.
struct SlamRecord {
  double t_s{0};
  int lap{0};
  core::Pose2 truth, estimate;
  Eigen::Matrix3d P_rr{Eigen::Matrix3d::Zero()};
  std::size_t landmarks{0}, archived{0}, loop_observations{0};
  bool place_match{false};  ///< a place match was given to the pipeline after this frame
};

class LoopClosureComparison {
 public:
  /// Throws std::invalid_argument for an unknown filter kind. `odometry`: the model of the samples (sigmas).
  LoopClosureComparison(LoopClosureOptions options, const sim::OdometryOptions& odometry);
  ~LoopClosureComparison();

  /// Feed the odometry samples up to the frame, then the frame itself, to every run. The first call
  /// initializes the runs at `truth`. Errors: "pipeline" when a frame is not processed.
  core::Status on_frame(const std::vector<sim::OdometrySample>& samples, const core::FeatureFrame& frame,
                        const core::Pose2& truth, int lap);
  /// A verified place match for the frame just given: the loop-closure runs take it.
  void on_place_match(const core::PlaceMatch& match);

  /// The loop-closure pipeline of the first filter (its landmark ids for keyframes).
  const estimation::SlamPipeline& reference() const;

  struct Run {
    std::string filter;
    bool loop_closure{false};
    std::unique_ptr<estimation::SlamPipeline> pipeline;
    std::vector<SlamRecord> records;
    std::size_t aliases{0}, matches{0};
  };
  const std::vector<Run>& runs() const { return runs_; }

  /// Per run: RMSE, per-lap RMSE, final error, covariance traces; and per filter the with/without ratios.
  nlohmann::json summary() const;
  /// Covariance trace and position error over time, with and without loop closure (one column per filter).
  core::Status plot(const std::string& path, const std::string& title) const;
  /// Per-frame CSV of every run.
  core::Status write_csv(const std::string& path) const;

 private:
  LoopClosureOptions opt_;
  estimation::OdometryIntegrator integrator_;
  std::vector<Run> runs_;
  bool initialized_{false};
  std::size_t skipped_{0};
};

}  // namespace dvslam::place::tool
