#pragma once
/// Live evaluation of a running deployment: subscribes to the ground truth, every estimator's pose,
/// diagnostics and map, and the services' status; at the end computes per-estimator RMSE against the
/// ground truth (poses matched by stamp), capture → pose latency, and writes the run's outputs.
/// Memory: a run of any length keeps only what the summary, the CSVs and the plot need — per pose
/// (stamp, x, y, θ, the planar covariance, reception wall time; 88 bytes, not the 400-byte message), per frame the wall times in flat arrays, and the newest map without descriptors.
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "dvslam/core/messages.hpp"
#include "dvslam/transport/pubsub.hpp"

namespace dvslam::launcher {

struct EstimatorResult {
  std::string filter;
  double rmse_position{0};  ///< m, over poses matched to ground truth by stamp
  double rmse_theta{0};     ///< rad
  std::size_t poses{0};     ///< poses received
  std::size_t matched{0};   ///< of which had a ground-truth pose with the same stamp
  double latency_ms_p50{0}, latency_ms_p99{0};
  std::size_t landmarks{0};  ///< size of the last map received
  double final_error_m{0};
  /// When the camera published its mounting (rt/dvslam/camera/extrinsics, e.g. KITTI): the metrics of
  /// the left camera's trajectory as the offline runner reports them (eval/trajectory_metrics.hpp), over
  /// every ground-truth frame (an estimate holds its last pose over frames it has not published).
  bool has_trajectory_metrics{false};
  double ate_rmse_m{0}, ate_se3_rmse_m{0}, rpe_trans_pct{0}, rpe_rot_deg_m{0}, final_err_pct{0};
  /// Consistency, under dvslam-sim's metrics.json names: the mean pose NEES of the matched poses (3 dof:
  /// 3 = consistent; a pose whose covariance is not positive definite is skipped), the fraction inside
  /// χ²(3)'s 95 % interval [0.216, 9.35], and the mean NIS of the updates (from the diagnostics; its
  /// expectation is the measurement dimension, 3 for stereo points).
  double anees_pose{0}, nees_in_95{0}, anis{0};
  /// Tracking status (the diagnostics' tracking_state, issue 20): how often the estimator relocalized
  /// and was lost, the data time from its first diagnostics to its first relocalization, and the
  /// position error of the pose it published there (NaN: never relocalized / no ground truth there).
  std::size_t relocalizations{0}, lost{0};
  double time_to_relocalize_s{0}, error_at_relocalization_m{0};
};

struct RunSummary {
  std::vector<EstimatorResult> estimators;
  std::uint64_t frames_published{0}, frames_processed{0};
  std::size_t ground_truth_poses{0};
  double latency_ms_p50{0}, latency_ms_p99{0};
  /// Per hop: capture → features published (image transport + front-end), features published → pose
  /// received (feature transport + estimator + pose transport), over every estimator.
  double frontend_hop_ms_p50{0}, frontend_hop_ms_p99{0}, estimator_hop_ms_p50{0}, estimator_hop_ms_p99{0};
  /// The last ServiceStatus of every service seen on rt/dvslam/status (received/processed/dropped/
  /// rejected and the named counters, e.g. rejected.nan).
  std::map<std::string, core::ServiceStatus> statuses;
};

/// One planar pose as kept by the evaluator (W frame: m, rad; variances m², rad²).
struct PoseRecord {
  core::TimeNs stamp_ns{0};
  double x{0}, y{0}, theta{0};
  double var_x{0}, var_y{0}, var_theta{0};
  core::TimeNs rx_wall_ns{0};  ///< when the evaluator received it (wall, ns since the epoch)
  double cov_xy{0}, cov_xtheta{0}, cov_ytheta{0};  ///< the off-diagonal of the planar covariance
  Eigen::Matrix3d covariance() const;
};

/// One map landmark as kept by the evaluator (W frame, m, m²).
struct MapRecord {
  std::uint64_t id{0};
  Eigen::Vector3d position{Eigen::Vector3d::Zero()};
  Eigen::Vector3d variance{Eigen::Vector3d::Zero()};  ///< diagonal of the covariance
  std::uint32_t observations{0};
};

class Evaluator {
 public:
  Evaluator(transport::Participant& participant, std::vector<std::string> estimators, std::string camera_service,
            std::string frontend_service);
  /// One line of progress ("ekf 120 poses, rmse 0.031 m | ...").
  std::string progress() const;
  RunSummary summarize() const;
  /// Write trajectory CSVs (groundtruth.csv, poses_<filter>.csv, map_<filter>.csv) into `dir`.
  void write_csvs(const std::string& dir) const;
  /// Ground truth (by stamp) and estimated trajectories (in reception order), for plots.
  std::vector<PoseRecord> ground_truth() const;
  std::vector<PoseRecord> poses(const std::string& filter) const;
  std::vector<MapRecord> map(const std::string& filter) const;
  std::map<std::string, core::ServiceStatus> statuses() const;
  /// The camera trajectories in KITTI's format (3×4 T_C0_Ck a line; world = the first frame's camera):
  /// the ground truth first, then one per estimator; empty without the camera's mounting.
  std::vector<std::pair<std::string, std::vector<core::Isometry3>>> camera_trajectories() const;

 private:
  struct PerFilter {
    std::vector<PoseRecord> poses;  // in reception order (a restarted estimator may repeat a stamp)
    std::vector<std::pair<core::TimeNs, core::TimeNs>> capture_wall;  // (stamp, capture wall time), diagnostics
    double nis_sum{0};        // Σ (mean NIS × updates) over the diagnostics
    std::optional<core::TimeNs> first_diagnostics;  // stamp of the first diagnostics
    std::vector<core::TimeNs> relocalized;          // stamps of the frames that relocalized
    std::size_t lost{0};                            // entries into `lost`
    std::string last_state;
    std::uint64_t updates{0};  // Σ updates
    std::vector<MapRecord> map;  // the newest map
    std::unique_ptr<transport::Subscriber<core::PoseWithCovarianceStamped>> pose_sub;
    std::unique_ptr<transport::Subscriber<core::EstimatorDiagnostics>> diag_sub;
    std::unique_ptr<transport::Subscriber<core::LandmarkArray>> map_sub;
  };
  EstimatorResult evaluate(const std::string& name, const PerFilter& f) const;

  mutable std::mutex mutex_;
  std::vector<std::string> names_;
  std::string camera_service_, frontend_service_;
  std::map<core::TimeNs, PoseRecord> gt_;
  std::map<core::TimeNs, core::Isometry3> gt3_;     ///< the full 3D ground truth (T_W_B), by stamp
  std::optional<core::Isometry3> T_B_C_;           ///< the camera's mounting, when published
  std::unique_ptr<transport::Subscriber<core::PoseWithCovarianceStamped>> extrinsics_sub_;
  /// T_C0_Ck of every ground-truth frame for the estimator `name` ("" = the ground truth); caller locks.
  std::vector<core::Isometry3> camera_trajectory(const std::string& name) const;
  std::map<std::string, core::ServiceStatus> status_;
  std::map<std::string, std::unique_ptr<PerFilter>> filters_;
  std::unique_ptr<transport::Subscriber<core::PoseWithCovarianceStamped>> gt_sub_;
  std::unique_ptr<transport::Subscriber<core::ServiceStatus>> status_sub_;
  struct FrameWall {
    core::TimeNs stamp_ns, capture_wall_ns, published_wall_ns;
  };
  std::vector<FrameWall> frame_wall_;  ///< per feature frame and estimator (from the diagnostics), in reception order
};

}  // namespace dvslam::launcher
