#pragma once
/// The paper's landmark-only simulation (ALGORITHMS.md §10; the paper §VI-A): a 16 m × 14 m area with
/// 60 static 3D landmark points, a random path driven anticlockwise by a unicycle robot (§2), a
/// stereo-like sensor (range limit, horizontal field of view) measuring landmark points in the robot
/// frame (§3.1). Everything is drawn from one seed.
///
/// Two noise regimes:
///  - `paper`: the filters' model exactly: white Gaussian velocity noise of std (σ_v, σ_ω) per sample
///    and white Gaussian measurement noise of std σ_z per axis.
///  - `paper-mismatch`: noise the model does not describe, while the filters still assume the nominal
///    σ: coloured AR(1) odometry noise, a 2 % odometry scale bias, measurement noise 3× σ_z with heavy
///    (Student-t) tails, and 1 % outlier measurements (a random point inside the field of view,
///    reported with the id of the landmark that was seen).
#include <Eigen/Core>
#include <cstdint>
#include <string>

#include "dvslam/core/config.hpp"
#include "dvslam/estimation/sequence.hpp"

namespace dvslam::sim {

/// The noise the filters assume (and, in `paper`, the noise applied).
struct PaperNoise {
  /// [choice] The paper's Table I did not survive extraction; these make dead reckoning drift by about a
  /// metre over the two laps (its Fig. 4 shows odometry "obviously incorrect").
  double sigma_v{0.1};   ///< std of the measured translational velocity per sample (m/s)
  double sigma_w{0.1};   ///< std of the measured rotational velocity per sample (rad/s)
  Eigen::Vector3d sigma_z{0.1, 0.1, 0.1};  ///< std of the measured point per robot-frame axis (m)
};

/// The departures from the model of `paper-mismatch`.
struct PaperMismatch {
  bool enabled{false};
  /// Odometry noise n_k = a n_{k−1} + √(1−a²) σ ξ_k (same marginal std σ, correlated in time).
  double odometry_ar_coefficient{0.8};
  /// Measured translational velocity = (1 + bias) × true + noise.
  double odometry_scale_bias{0.02};
  /// Measurement noise std = factor × σ_z, Student-t distributed with `student_t_dof` dof.
  double measurement_noise_factor{3.0};
  double student_t_dof{3.0};
  /// Fraction of measurements replaced by a random point in the field of view.
  double outlier_probability{0.01};
};

struct PaperScenarioOptions {
  double width{16.0};    ///< area along x (m), from 0
  double height{14.0};   ///< area along y (m), from 0
  int num_landmarks{60};
  double landmark_z_min{0.2};  ///< landmark height range (m)
  double landmark_z_max{2.5};
  double dt{0.1};        ///< sample period (s): odometry and frames
  int laps{2};           ///< anticlockwise laps of the random path
  int waypoints_per_lap{10};
  double path_margin{1.5};  ///< minimum distance of the path from the area border (m)
  double speed{0.5};      ///< cruise speed (m/s)
  double max_turn_rate{0.8};  ///< |ω| limit (rad/s)
  double max_range{7.0};  ///< sensor range (m)
  double min_range{0.5};
  double fov_deg{100.0};  ///< horizontal field of view (deg), centred on the robot's x axis
  PaperNoise noise;
  PaperMismatch mismatch;

  /// The two named scenarios.
  static PaperScenarioOptions paper();
  static PaperScenarioOptions paper_mismatch();
  /// "paper" | "paper-mismatch"; throws std::invalid_argument otherwise.
  static PaperScenarioOptions named(const std::string& name);

  void load(core::ConfigNode& n);
  /// Throws core::ConfigError for inconsistent values.
  void validate() const;
};

/// A generated run: the input sequence (landmark ids 1..N, oracle association) plus the true controls.
struct PaperRun {
  estimation::Sequence sequence;
  PaperNoise assumed_noise;
};

/// Generates one run of the scenario from `seed` (the same seed gives the same run).
PaperRun generate_paper_run(const PaperScenarioOptions& options, std::uint64_t seed);

}  // namespace dvslam::sim
