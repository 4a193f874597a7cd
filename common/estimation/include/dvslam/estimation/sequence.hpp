#pragma once
/// An offline input sequence (timed odometry controls and observation frames, with optional ground
/// truth) and the record of a run over it. The paper's simulation (common/sim), the MRCLAM reader
/// (common/datasets) and the CSV export all produce a Sequence, so every filter runs on identical input;
/// the loop that drives a SlamFilter over it is eval::run_sequence (common/eval/run_sequence.hpp).
#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "dvslam/core/pose2.hpp"
#include "dvslam/core/time.hpp"
#include "dvslam/estimation/filter.hpp"

namespace dvslam::estimation {

/// Measured velocities, held from t_ns until the next control (zero-order hold).
struct ControlSample {
  core::TimeNs t_ns{0};
  double v{0.0};  ///< m/s
  double w{0.0};  ///< rad/s
  /// Power spectral density of the velocity noise, diag(σ_v², σ_ω²)·T₀ for noise of std σ per sample of
  /// period T₀ (m²/s, rad²/s). Over a predicted interval T the filter gets M = M_density / T, so the
  /// process noise Q = F_u M F_uᵀ ∝ T adds up the same however an interval is split by measurements.
  Eigen::Matrix2d M_density{Eigen::Matrix2d::Identity() * 1e-5};
};

/// The observations of one time step (a stereo frame, or the range-bearing readings of one instant).
struct ObservationFrame {
  core::TimeNs t_ns{0};
  std::vector<Observation> observations;
};

struct StampedPose {
  core::TimeNs t_ns{0};
  core::Pose2 pose;
};

/// A true landmark position in W (m); z = 0 for planar landmarks.
struct TruthLandmark {
  std::uint64_t id{0};
  Eigen::Vector3d position{Eigen::Vector3d::Zero()};
};

struct Sequence {
  std::string name;
  core::TimeNs t0_ns{0};   ///< start time (the filter is initialized here)
  core::TimeNs end_ns{0};  ///< process events up to and including this time
  core::Pose2 start_pose;
  Eigen::Matrix3d start_covariance{Eigen::Matrix3d::Identity() * 1e-9};
  std::vector<ControlSample> controls;   ///< sorted by time
  std::vector<ObservationFrame> frames;  ///< sorted by time
  std::vector<StampedPose> ground_truth; ///< sorted by time; may be empty
  std::vector<TruthLandmark> landmarks;  ///< may be empty
};

/// The filter's state after the events of one time stamp.
struct RunStep {
  core::TimeNs t_ns{0};
  core::Pose2 pose;
  Eigen::Matrix3d P{Eigen::Matrix3d::Zero()};
  int updates{0}, new_landmarks{0}, rejected{0};
  double nis_sum{0.0};
  bool had_frame{false};
  /// Wall time of the predict + update calls at this stamp (ns).
  std::int64_t step_ns{0};
  /// RMS landmark position error against Sequence::landmarks (m; NaN when not evaluated / no match;
  /// eval::map_rmse).
  double map_rmse{0.0};
  int map_matched{0};
  std::vector<Eigen::Vector3d> psi_diagonal;  ///< ASVSF diag Ψ of this step's updates
  std::vector<VecX6> posterior_errors;        ///< SVSF/ASVSF ē of this step's updates
};

struct RunResult {
  std::string filter;
  std::vector<RunStep> steps;
  std::vector<LandmarkEstimate> final_map;
  std::int64_t total_updates{0}, total_new_landmarks{0}, total_rejected{0};
};

struct RunOptions {
  /// Evaluate the map error every this many frames (0: only at the end). Each evaluation reads one
  /// landmark estimate per true landmark.
  int map_error_every{1};
  /// Keep ASVSF/SVSF diagnostics (Ψ, ē) per step.
  bool keep_diagnostics{true};
  /// Called with the fraction done (0..1), about every 1 %.
  std::function<void(double)> progress;
};

}  // namespace dvslam::estimation
