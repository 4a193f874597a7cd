#pragma once
/// Evaluation metrics (ALGORITHMS.md §10): RMSE over time of x, y, θ (wrapped), position and map;
/// ATE after SE(2) alignment (Umeyama without scale); pose NEES and ANEES with χ² bounds.
#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "dvslam/core/pose2.hpp"
#include "dvslam/estimation/sequence.hpp"

namespace dvslam::eval {

/// RMS of a series (NaN entries skipped; NaN when nothing is left).
double rms(const std::vector<double>& v);
double mean_finite(const std::vector<double>& v);
double stddev_finite(const std::vector<double>& v);

/// Pose NEES eᵀ P⁻¹ e of the error e = (x, y, wrap(θ)) (NaN when P is not positive definite).
double pose_nees(const Eigen::Vector3d& e, const Eigen::Matrix3d& P);

/// The two-sided `prob` interval of the ANEES of `runs` Monte-Carlo runs of a `dof`-dimensional error:
/// [χ²((1−prob)/2, runs·dof), χ²((1+prob)/2, runs·dof)] / runs.
struct Interval {
  double lo{0.0}, hi{0.0};
};
Interval anees_interval(int dof, int runs, double prob = 0.95);

/// Ground truth at time t by linear interpolation (θ along the shorter arc); empty outside the truth's
/// span or when the bracketing samples are more than max_gap_s apart.
std::optional<core::Pose2> interpolate_pose(const std::vector<estimation::StampedPose>& truth, core::TimeNs t, double max_gap_s);

/// SE(2) alignment of `est` onto `truth` (least squares over corresponding positions, no scale): the
/// transform T with truth ≈ T ⊕ est and the RMSE of the aligned positions.
struct Se2Alignment {
  core::Pose2 T;
  double rmse{0.0};
};
Se2Alignment align_se2(const std::vector<Eigen::Vector2d>& truth, const std::vector<Eigen::Vector2d>& est);

/// Errors of one run over time (estimate − truth), at the recorded steps that have ground truth.
struct ErrorSeries {
  std::vector<double> t_s;   ///< time since the sequence start (s)
  std::vector<int> step;     ///< index into RunResult::steps
  std::vector<double> ex, ey, etheta, epos;  ///< m, m, rad (wrapped), m
  std::vector<double> nees;  ///< pose NEES (3 dof)
  std::vector<double> map_t_s, map_rmse;     ///< map error over time, where evaluated
  std::vector<Eigen::Vector2d> truth_xy, est_xy;
};
struct ErrorOptions {
  double max_truth_gap_s{0.5};  ///< no truth across gaps longer than this
  bool frames_only{false};      ///< only steps with a measurement frame
  int stride{1};                ///< keep every stride-th eligible step
};
ErrorSeries error_series(const estimation::Sequence& seq, const estimation::RunResult& run, const ErrorOptions& opt = {});

/// The scalar metrics of one run.
struct RunMetrics {
  double rmse_x{0.0}, rmse_y{0.0}, rmse_theta{0.0}, rmse_position{0.0};
  double rmse_map{0.0};           ///< of the final map (m); NaN when no landmark matched
  int map_landmarks{0};
  double ate_position_rmse{0.0};  ///< after SE(2) alignment (m)
  double mean_nees{0.0};
  double step_time_us_median{0.0};  ///< median over steps with a frame (µs)
  int samples{0};
  /// NIS: Σ eᵀ S⁻¹ e over the run's updates, their number, and the measurement dimension (the NIS's
  /// expectation per update; 0 when unknown).
  double nis_sum{0.0};
  std::int64_t nis_updates{0};
  int z_dim{0};
};
RunMetrics run_metrics(const estimation::Sequence& seq, const estimation::RunResult& run, const ErrorSeries& errors);

}  // namespace dvslam::eval

namespace dvslam::eval {

/// One filter's run over a sequence with its evaluation.
struct FilterRun {
  std::string filter;
  estimation::RunResult result;
  ErrorSeries errors;
  RunMetrics metrics;
};
/// run_sequence + error_series + run_metrics.
FilterRun run_and_evaluate(estimation::SlamFilter& filter, const estimation::Sequence& seq, const ErrorOptions& error_options = {},
                           const estimation::RunOptions& run_options = {});

}  // namespace dvslam::eval
