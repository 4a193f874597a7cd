#pragma once
/// Measurement models of one landmark observation (ALGORITHMS.md §3): the stereo 3D point in the
/// robot frame (§3.1) and planar range-bearing (§3.3). The monocular inverse-depth pixel model (§4.2)
/// implements the same interface. Each model provides the prediction ẑ = h(r, m) with its Jacobians,
/// the residual (wrapping angles) and the inverse used to initialize a new landmark.
#include <limits>
#include <memory>
#include <optional>
#include <string>

#include "dvslam/core/pose2.hpp"
#include "dvslam/estimation/types.hpp"

namespace dvslam::estimation {

/// A new landmark from the inverse observation model: m = g(r, z), with Jacobians so that the filter
/// can augment its covariance: P_mm = G_r P_rr G_rᵀ + G_z R G_zᵀ + P_extra, P_m· = G_r P_r· (§3.1).
struct LandmarkInit {
  VecX6 m;        ///< landmark mean (d)
  MatX3 G_r;      ///< ∂g/∂r (d×3)
  MatX6 G_z;      ///< ∂g/∂z (d×dim z)
  MatX6 P_extra;  ///< prior covariance of directions the measurement does not observe (d×d; inverse depth ρ)
};

class MeasurementModel {
 public:
  virtual ~MeasurementModel() = default;
  virtual std::string name() const = 0;
  virtual LandmarkKind landmark_kind() const = 0;
  int landmark_dim() const { return estimation::landmark_dim(landmark_kind()); }
  virtual int z_dim() const = 0;

  /// ẑ = h(r, m). J_z_r: ∂h/∂r (z×3), J_z_m: ∂h/∂m (z×d). Empty when m cannot be observed from r (e.g.
  /// behind the camera, at the robot's position).
  virtual std::optional<VecX6> predict(const core::Pose2& r, const VecX6& m, MatX3* J_z_r = nullptr,
                                       MatX6* J_z_m = nullptr) const = 0;

  /// The innovation z − ẑ, with angular components wrapped to (-π, π].
  virtual VecX6 residual(const VecX6& z, const VecX6& z_hat) const { return z - z_hat; }

  /// Initialize a landmark from one observation. Empty when it is degenerate.
  virtual std::optional<LandmarkInit> initialize(const core::Pose2& r, const Observation& obs) const = 0;
};

/// The directions of the planar SLAM state that no observation of one landmark can observe (the
/// nullspace of the linearized system: global translation in x, y and rotation about W's z axis):
/// U = [N_r; N_m], (3 + d)×3, columns (t_x, t_y, rotation), N_r at the robot pose r, N_m at the landmark
/// parameters m of the given kind (point: its position; inverse depth: the anchor moves, the azimuth
/// turns). For every model here h(r, m) = h(g(r), g(m)) for a planar motion g, so [H_r H_m] U = 0 at
/// the exact Jacobians.
Eigen::Matrix<double, Eigen::Dynamic, 3, 0, 9, 3> unobservable_directions(const core::Pose2& r, LandmarkKind kind,
                                                                         const VecX6& m);

/// The observability-constrained Jacobians (OC-EKF): [H_r H_m] ← [H_r H_m](I − U (UᵀU)⁻¹ Uᵀ), the
/// closest ones (Frobenius) with [H_r H_m] U = 0, U = unobservable_directions(r, kind, m).
void constrain_to_observability(const core::Pose2& r, LandmarkKind kind, const VecX6& m, MatX3& H_r, MatX6& H_m);

/// §3.1: z = R(θ)ᵀ (m − p), p = (x, y, 0); 3D point landmarks in W, measurement in B (m).
class StereoPointModel final : public MeasurementModel {
 public:
  std::string name() const override { return "stereo_point"; }
  LandmarkKind landmark_kind() const override { return LandmarkKind::kPoint3; }
  int z_dim() const override { return 3; }
  std::optional<VecX6> predict(const core::Pose2& r, const VecX6& m, MatX3* J_z_r, MatX6* J_z_m) const override;
  std::optional<LandmarkInit> initialize(const core::Pose2& r, const Observation& obs) const override;
};

/// §3.3: z = (√q, atan2(δy, δx) − θ), δ = (mx − x, my − y); planar point landmarks (PR table 10.1).
class RangeBearingModel final : public MeasurementModel {
 public:
  /// Observations closer than `min_range` (m) are rejected as degenerate; new landmarks are not
  /// initialized from readings beyond `max_init_range` (m; such readings still update known landmarks).
  explicit RangeBearingModel(double min_range = 1e-3, double max_init_range = std::numeric_limits<double>::infinity())
      : min_range_(min_range), max_init_range_(max_init_range) {}
  std::string name() const override { return "range_bearing"; }
  LandmarkKind landmark_kind() const override { return LandmarkKind::kPoint2; }
  int z_dim() const override { return 2; }
  std::optional<VecX6> predict(const core::Pose2& r, const VecX6& m, MatX3* J_z_r, MatX6* J_z_m) const override;
  VecX6 residual(const VecX6& z, const VecX6& z_hat) const override;
  std::optional<LandmarkInit> initialize(const core::Pose2& r, const Observation& obs) const override;

 private:
  double min_range_;
  double max_init_range_;
};

}  // namespace dvslam::estimation
