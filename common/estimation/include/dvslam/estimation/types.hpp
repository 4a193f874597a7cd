#pragma once
/// Basic estimation types shared by every filter (ALGORITHMS.md §2, §3, §5).
#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <cstdint>
#include <string>
#include <vector>

#include "dvslam/core/pose2.hpp"
#include "dvslam/core/time.hpp"

namespace dvslam::estimation {

/// Small vectors/matrices up to 6 (measurement ≤ 3, landmark ≤ 6): heap-free dynamic sizes.
using VecX6 = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, 6, 1>;
using MatX6 = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 6, 6>;
/// Jacobian of a measurement (≤ 3 rows) with respect to the pose (3 columns).
using MatX3 = Eigen::Matrix<double, Eigen::Dynamic, 3, 0, 6, 3>;

/// A wheel-odometry control over one interval (§2): measured velocities and their noise.
struct Control {
  double v{0.0};   ///< translational velocity (m/s), body x
  double w{0.0};   ///< rotational velocity (rad/s), about z
  double dt{0.0};  ///< interval T = t_k+1 − t_k (s)
  Eigen::Matrix2d M{Eigen::Matrix2d::Identity() * 1e-4};  ///< covariance of (v, w) noise (m²/s², rad²/s²)
  /// Lateral velocity (m/s, body y) and its variance (m²/s²): 0 for wheel odometry (a wheeled robot does
  /// not slide sideways); the visual motion of a point that is not on the rear axle has some (§2 ext.).
  double vy{0.0};
  double var_vy{0.0};
};

/// Landmark parameterizations (§4).
enum class LandmarkKind : std::uint8_t {
  kPoint2 = 2,        ///< planar point (mx, my) in W (range-bearing, §3.3)
  kPoint3 = 3,        ///< 3D point (mx, my, mz) in W (stereo, §3.1)
  kInverseDepth = 6,  ///< (x0, y0, z0, θa, φa, ρ) (monocular, §4.2)
};
inline int landmark_dim(LandmarkKind k) { return static_cast<int>(k); }

/// One observation of one landmark at the current time step.
struct Observation {
  /// Landmark identity: the simulator's true id ("oracle"), the MRCLAM subject id, or the front-end's
  /// track id. 0 means unknown: the filter's data association (Mahalanobis NN + χ² gate) decides.
  std::uint64_t landmark_id{0};
  VecX6 z;  ///< the measurement in the model's space (e.g. 3D point in B (m); range (m), bearing (rad))
  MatX6 R;  ///< its covariance
};

/// A landmark's estimate, for maps and outputs.
struct LandmarkEstimate {
  std::uint64_t id{0};
  LandmarkKind kind{LandmarkKind::kPoint3};
  VecX6 mean;        ///< in the landmark's parameterization
  MatX6 covariance;  ///< marginal covariance (exact for EKF/EIF; SEIF: from its recovered mean/marginals)
  std::uint32_t observations{0};
  bool active{false};
};

/// What one update() call did (sequential updates, §5).
struct UpdateReport {
  int updates{0};        ///< observations that updated an existing landmark
  int new_landmarks{0};  ///< observations that initialized a landmark
  int rejected{0};       ///< gated out / failed (behind the camera, singular S, ...)
  double nis_sum{0.0};   ///< Σ eᵀ S⁻¹ e over the updates (NIS), for consistency diagnostics
  std::vector<Eigen::Vector3d> psi_diagonal;  ///< ASVSF: diag Ψ per update (paper Fig. 8)
  std::vector<VecX6> posterior_errors;        ///< SVSF/ASVSF: a posteriori errors ē per update (Fig. 7)
  std::vector<std::uint64_t> associated_ids;  ///< per input observation: the landmark used (0: rejected)
};

/// A filter's complete state as plain data, for checkpoints and restarts (the estimator service
/// serializes it; the filter restores it exactly). Covariance-form filters fill `dense` with P (n×n);
/// information-form filters fill `dense` (EIF: Ω) or `sparse_triplets` (SEIF: Ω's non-zeros) and `xi`.
struct FilterSnapshot {
  std::string filter;                ///< "ekf", "svsf", "asvsf", "eif", "seif"
  Eigen::VectorXd mean;              ///< μ (n)
  Eigen::MatrixXd dense;             ///< P or Ω (n×n) — empty when sparse
  std::vector<Eigen::Triplet<double>> sparse_triplets;  ///< SEIF Ω (upper and lower) — empty when dense
  Eigen::VectorXd xi;                ///< information vector (information form only)
  struct Slot {
    std::uint64_t id{0};
    LandmarkKind kind{LandmarkKind::kPoint3};
    std::uint32_t observations{0};
    VecX6 posterior_error;           ///< SVSF/ASVSF ē_j (empty when none yet)
    bool active{false};
  };
  std::vector<Slot> landmarks;       ///< in state order
  std::vector<double> extra;         ///< filter-specific scalars (e.g. SEIF round-robin cursor)
};

}  // namespace dvslam::estimation
