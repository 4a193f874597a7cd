#pragma once
/// The one interface every SLAM filter implements (EKF, SVSF, ASVSF — covariance form; EIF, SEIF —
/// information form). A step is: predict(control) for each odometry interval, then update(observations)
/// with the observations of one frame, processed sequentially one landmark at a time (§5).
///
/// Landmark identity: an observation with landmark_id ≠ 0 updates that landmark if the filter has it,
/// and initializes it (appending it to the state, §6) otherwise. landmark_id == 0 asks the filter to
/// associate by Mahalanobis nearest neighbour with a χ² gate (§5.1); unmatched ones become new
/// landmarks with ids drawn from `FilterOptions::auto_id_base` upwards. Landmarks are never silently
/// dropped from the map (§6 [choice]).
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "dvslam/core/pose2.hpp"
#include "dvslam/estimation/measurement_models.hpp"
#include "dvslam/estimation/motion_model.hpp"
#include "dvslam/estimation/types.hpp"

namespace dvslam::estimation {

/// Options common to every filter.
struct FilterOptions {
  MotionModelOptions motion;
  /// χ² probability of the association gate for id-less observations (§5.1: 0.999).
  double association_gate_probability{0.999};
  /// Gate known-id updates too (reject an observation whose innovation is beyond the gate). On by
  /// default (issue 19: what every deployment, dvslam-sim on worlds and sequences and MRCLAM run: tracks
  /// from a real front-end and real data contain wrong associations). The paper's oracle-id simulation
  /// turns it off (sim::paper_filter_options): there every observation is used, as in the paper.
  bool gate_known_ids{true};
  /// First id given to landmarks created from id-less observations.
  std::uint64_t auto_id_base{1ull << 62};
  /// First-estimate Jacobians (FEJ-EKF, Huang, Mourikis & Roumeliotis 2008/2010; covariance filters):
  /// a landmark's measurement Jacobians are evaluated at its first estimate and at the pose propagated
  /// to the frame (before the frame's updates), and the motion Jacobian's heading column at the
  /// propagated poses, F_r[0:2, 2] = J (p_k+1|k − p_k|k−1). The residual stays z − h(current
  /// estimate). The standard EKF's Jacobians at the latest estimate give the unobservable global
  /// heading spurious information (the EKF-SLAM inconsistency); FEJ keeps the observability of the
  /// linearized system that of the non-linear one. On by default (measured, issue #18): MRCLAM 6 EKF
  /// pose ANEES 7.7/6.0/3.0/38.4/12.7 → 4.6/5.0/2.9/8.9/4.6 on robots 1-5 (mean position RMSE
  /// 0.47 → 0.35 m); two laps of office_loop 268.6 → 98.2 (RMSE 0.062 → 0.063 m) before the landmark
  /// drift, 4.1 → 2.1 with it (RMSE 0.038 → 0.048 m); the paper scenario unchanged (2.42 / 2.41).
  bool first_estimate_jacobians{true};
  /// Observability-constrained measurement Jacobians (OC-EKF, Huang, Mourikis & Roumeliotis 2010,
  /// §V; with first_estimate_jacobians): the Jacobians at the latest estimate, projected onto the
  /// closest (Frobenius) ones that keep the unobservable directions unobservable,
  /// H* = H (I − U (UᵀU)⁻¹ Uᵀ), U = [N_r; N_m] the planar translation and rotation at the
  /// propagated pose and the landmark's first estimate (unobservable_directions). FEJ's Jacobians
  /// satisfy the same constraint but take the gradient at the first estimate, which a landmark placed
  /// while the pose was poorly known keeps for good; OC takes it at the best estimate. The motion
  /// Jacobian stays FEJ's. Off by default (measured in issue 18: see README "Covariances").
  bool observability_constrained{false};

  /// YAML keys: association_gate_probability, gate_known_ids, auto_id_base, first_estimate_jacobians,
  /// observability_constrained, motion: {exact_arc, q_floor_xy, q_floor_theta}.
  template <class V>
  void fields(V& v) {
    v("association_gate_probability", association_gate_probability, core::Range{0.0, 1.0, true, true});
    v("gate_known_ids", gate_known_ids);
    v("auto_id_base", auto_id_base, core::Range{1.0, 1.9e19});
    v("first_estimate_jacobians", first_estimate_jacobians);
    v("observability_constrained", observability_constrained);
    v.child("motion", motion);
  }
};

/// Throws core::ConfigError ("<where>", key) when a FilterOptions value is out of range.
inline void validate_filter_options(const FilterOptions& o, const std::string& where = "<options>") {
  core::check_options(o, where);
}

/// The predicted measurement of an observation if it were of a given landmark.
struct Innovation {
  VecX6 e;            ///< z − h(μ) (angles wrapped)
  MatX6 S;            ///< H P Hᵀ + R (SEIF: with the Markov-blanket marginal of the landmark)
  double mahalanobis2{0.0};  ///< eᵀ S⁻¹ e
};

class SlamFilter {
 public:
  virtual ~SlamFilter() = default;

  /// "ekf", "svsf", "asvsf", "eif" or "seif".
  virtual std::string kind() const = 0;

  /// Start from pose r0 with covariance P0 and an empty map.
  virtual void initialize(const core::Pose2& r0, const Eigen::Matrix3d& P0) = 0;

  /// Motion update with one odometry interval (§2, §5).
  virtual void predict(const Control& u) = 0;

  /// Measurement update with the observations of one time step (sequential, §5).
  virtual UpdateReport update(const std::vector<Observation>& observations) = 0;

  /// Current robot pose estimate and its 3×3 covariance (x, y, θ).
  virtual core::Pose2 pose() const = 0;
  virtual Eigen::Matrix3d pose_covariance() const = 0;

  virtual std::size_t num_landmarks() const = 0;
  virtual bool has_landmark(std::uint64_t id) const = 0;
  /// The ids of all landmarks, in state order.
  virtual std::vector<std::uint64_t> landmark_ids() const = 0;
  /// One landmark's estimate (mean + marginal covariance).
  virtual std::optional<LandmarkEstimate> landmark(std::uint64_t id) const = 0;
  /// The whole map (SEIF: runs an exact mean recovery first).
  virtual std::vector<LandmarkEstimate> landmarks() const = 0;

  /// The innovation of `obs` against landmark `id` without changing the state (gating, association).
  virtual std::optional<Innovation> innovation(const Observation& obs, std::uint64_t id) const = 0;

  /// Complete state for checkpoints; restore() reproduces the filter exactly.
  virtual FilterSnapshot snapshot() const = 0;
  virtual void restore(const FilterSnapshot& snapshot) = 0;

  /// The measurement model the filter was built with.
  virtual const MeasurementModel& model() const = 0;

  /// Active window (§6 [choice]): remove landmarks from the filter state — exact marginalization for a
  /// covariance filter (their rows and columns are dropped) — so that the per-update cost stays bounded;
  /// the caller keeps their estimates in its map and may bring one back with insert_landmark (its
  /// cross-covariances with the rest are then lost: zero). The SEIF marginalizes them out of its
  /// information form when SeifOptions::archiving is set; the EIF keeps every landmark. Returns the
  /// number removed.
  virtual std::size_t remove_landmarks(const std::vector<std::uint64_t>& /*ids*/) { return 0; }
  /// Re-insert an archived landmark with its mean and marginal covariance. False if unsupported,
  /// already present or inconsistent.
  virtual bool insert_landmark(const LandmarkEstimate& /*landmark*/) { return false; }
  virtual bool supports_archiving() const { return false; }
  /// Landmark random walk (a track's drifting point): P_mm += Q (Q d×d in the landmark's coordinates,
  /// W for XYZ points), the mean unchanged. False when unsupported or the id is unknown.
  virtual bool add_landmark_noise(std::uint64_t /*id*/, const MatX6& /*Q*/) { return false; }
};

}  // namespace dvslam::estimation
