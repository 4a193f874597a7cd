#pragma once
/// Metrics of 3D trajectories the way the KITTI odometry benchmark and visual-odometry papers report
/// them, on per-frame poses T_W_C (camera → world, world = the first frame's camera, both trajectories
/// starting at the same pose):
///   - ATE unaligned: RMS of ‖t_est,i − t_gt,i‖ over the frames (m);
///   - ATE after the rigid alignment (rotation + translation, no scale; Umeyama) of the estimated
///     positions onto the true ones (m);
///   - RPE (KITTI devkit, evaluate_odometry.cpp): for every start frame i and every length L of
///     `lengths`, the first frame j whose path length from i (along the ground truth) reaches L; the
///     error E = (T_est,i⁻¹ T_est,j)⁻¹ (T_gt,i⁻¹ T_gt,j); translation error ‖t_E‖ / L (reported in %),
///     rotation error angle(R_E) / L (deg/m), averaged over all (i, L). The devkit steps i by 10
///     frames; `step` (default 1: every sub-segment) says how far;
///   - final error: ‖t_est,N − t_gt,N‖ / path length (%).
#include <vector>

#include "dvslam/core/se3.hpp"

namespace dvslam::eval {

struct TrajectoryMetricsOptions {
  std::vector<double> lengths{10.0, 20.0, 30.0};  ///< m
  int step{1};                                    ///< start frames of the RPE sub-segments
};

struct TrajectoryMetrics {
  double ate_rmse_m{0};
  double ate_se3_rmse_m{0};
  double rpe_trans_pct{0};
  double rpe_rot_deg_m{0};
  int rpe_segments{0};  ///< sub-segments averaged (0: the path is shorter than every length)
  double final_err_m{0};
  double final_err_pct{0};
  double path_length_m{0};         ///< of the ground truth
  std::vector<double> distance_m;  ///< path length along the ground truth at every frame
  std::vector<double> error_m;     ///< unaligned position error at every frame
};

/// `gt` and `est` have one pose per frame (same length ≥ 2).
TrajectoryMetrics trajectory_metrics(const std::vector<core::Isometry3>& gt, const std::vector<core::Isometry3>& est,
                                     const TrajectoryMetricsOptions& options = {});

}  // namespace dvslam::eval
