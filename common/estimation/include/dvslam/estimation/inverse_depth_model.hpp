#pragma once
/// Monocular measurement models (ALGORITHMS.md §3.4, §4.2): an undistorted pixel of the left camera
/// observing
/// - an inverse-depth landmark y = (x0, y0, z0, θa, φa, ρ) (InverseDepthModel, LandmarkKind::kInverseDepth):
///   anchor = camera centre in W at the first sight (m), azimuth θa and elevation φa of the ray in W
///   (rad; the z-up direction vector m(θa, φa) = (cos φa cos θa, cos φa sin θa, sin φa) of §4.2
///   [choice]) and inverse depth ρ (1/m) along it; the point is P_W = (x0, y0, z0) + m/ρ;
/// - an XYZ point in W (MonoPointModel, LandmarkKind::kPoint3): what an inverse-depth landmark becomes
///   once its linearity index L drops below the threshold (convert_linear_landmarks, §4.2).
///
/// Frames (§1): robot r = (x, y, θ) in W; camera C (z forward, x right, y down) mounted at T_B_C, so
/// R_WC = R_z(θ) R_BC and t_WC = (x, y, 0) + R_z(θ) t_BC. Measurement z = (u, v) in px, undistorted
/// (the front-end's rectified pixels; a distorted camera's pixels must be undistorted first), R in px².
///
/// Usage with a covariance-form filter (EKF, SVSF, ASVSF):
///   auto id = std::make_shared<InverseDepthModel>(rig.left, rig.T_B_C);
///   auto f = make_filter("ekf", id);
///   dynamic_cast<CovarianceSlamFilter&>(*f).set_model_for_kind(id->point_model());
///   ... f->update(pixel observations) ...; convert_linear_landmarks(cf, *id);
#include <memory>
#include <optional>

#include "dvslam/core/camera.hpp"
#include "dvslam/core/se3.hpp"
#include "dvslam/estimation/measurement_models.hpp"

namespace dvslam::estimation {

class CovarianceSlamFilter;

/// The XYZ position in W of a landmark estimate: a 3D point as it is, an inverse-depth landmark
/// converted (§4.2; empty when ρ ≤ 1e-6: at infinity), with its covariance J P Jᵀ when `covariance`
/// is given. Empty for planar landmarks.
std::optional<Eigen::Vector3d> landmark_xyz(const LandmarkEstimate& e, Eigen::Matrix3d* covariance = nullptr);

struct InverseDepthOptions {
  double rho0{0.1};             ///< initial inverse depth ρ0 (1/m), §4.2 default
  double sigma_rho{0.5};        ///< its standard deviation σ_ρ (1/m), §4.2 default (covers ∞ within 2σ)
  double min_depth{0.05};       ///< m: predictions with h_z below (behind / at the camera) are rejected
  double linearity_threshold{0.1};  ///< convert to XYZ when L < this (§4.2)
};

/// §4.2: z = π(h_C), h_C = R_CW (ρ((x0, y0, z0) − t_WC) + m(θa, φa)), π the pinhole projection.
class InverseDepthModel final : public MeasurementModel {
 public:
  /// `camera`: the (rectified, undistorted) left camera; `T_B_C`: its pose on the robot (m).
  /// Throws std::invalid_argument for an unusable camera or options.
  InverseDepthModel(core::PinholeCamera camera, core::Isometry3 T_B_C, InverseDepthOptions options = {});

  std::string name() const override { return "inverse_depth_pixel"; }
  LandmarkKind landmark_kind() const override { return LandmarkKind::kInverseDepth; }
  int z_dim() const override { return 2; }
  /// J_z_r (2×3) through R_CW and t_WC; J_z_m (2×6) = ∂π/∂h_C · [ρ R_CW, R_CW ∂m/∂θa, R_CW ∂m/∂φa,
  /// R_CW ((x0,y0,z0) − t_WC)]. Empty when the point is behind the camera or closer than min_depth
  /// (h_C = ρ·P_C, so h_z ≤ 0 or, for ρ > 0, h_z < ρ·min_depth), or the input is not finite.
  std::optional<VecX6> predict(const core::Pose2& r, const VecX6& m, MatX3* J_z_r = nullptr,
                               MatX6* J_z_m = nullptr) const override;
  /// Anchor = t_WC, (θa, φa) of the ray R_WC ((u − cu)/fu, (v − cv)/fv, 1), ρ = ρ0; G_r (6×3), G_z (6×2)
  /// and P_extra = diag(0, 0, 0, 0, 0, σ_ρ²).
  std::optional<LandmarkInit> initialize(const core::Pose2& r, const Observation& obs) const override;

  /// The XYZ point of an inverse-depth vector and J = ∂P/∂y = [I3, (1/ρ)∂m/∂θa, (1/ρ)∂m/∂φa, −m/ρ²] (3×6).
  static Eigen::Vector3d to_point(const VecX6& y, Eigen::Matrix<double, 3, 6>* J = nullptr);
  /// m(θa, φa) and its two partial derivatives.
  static Eigen::Vector3d direction(double theta_a, double phi_a, Eigen::Vector3d* dm_dtheta = nullptr,
                                   Eigen::Vector3d* dm_dphi = nullptr);
  /// Linearity index L = 4 σ_d |cos α| / d1 (§4.2): σ_d = σ_ρ/ρ², d1 = distance of the point from the
  /// camera at pose r, α = the parallax angle between the anchor's ray m and the current ray.
  /// `sigma_rho` = √P_ρρ of the landmark. Infinite when ρ ≤ 0.
  double linearity_index(const core::Pose2& r, const VecX6& y, double sigma_rho) const;

  /// Camera pose in W for a robot pose (R_WC = R_z(θ) R_BC, t_WC = (x, y, 0) + R_z(θ) t_BC).
  core::Isometry3 T_W_C(const core::Pose2& r) const;
  const core::PinholeCamera& camera() const { return camera_; }
  const core::Isometry3& T_B_C() const { return T_B_C_; }
  const InverseDepthOptions& options() const { return opt_; }
  /// The pixel model for XYZ landmarks with the same camera (what converted landmarks use).
  std::shared_ptr<const MeasurementModel> point_model() const;

 private:
  core::PinholeCamera camera_;
  core::Isometry3 T_B_C_;
  InverseDepthOptions opt_;
};

/// The monocular pixel of an XYZ landmark in W: z = π(R_CW (m − t_WC)), J_z_m = ∂π/∂h_C R_CW.
/// Initialization is impossible from one pixel (empty): XYZ landmarks come from conversion.
class MonoPointModel final : public MeasurementModel {
 public:
  MonoPointModel(core::PinholeCamera camera, core::Isometry3 T_B_C, double min_depth = 0.05);
  std::string name() const override { return "mono_point_pixel"; }
  LandmarkKind landmark_kind() const override { return LandmarkKind::kPoint3; }
  int z_dim() const override { return 2; }
  std::optional<VecX6> predict(const core::Pose2& r, const VecX6& m, MatX3* J_z_r = nullptr,
                               MatX6* J_z_m = nullptr) const override;
  std::optional<LandmarkInit> initialize(const core::Pose2&, const Observation&) const override { return std::nullopt; }

 private:
  core::PinholeCamera camera_;
  core::Isometry3 T_B_C_;
  double min_depth_;
};

/// §4.2: converts every inverse-depth landmark of `filter` whose linearity index (at the filter's
/// current pose, with its marginal σ_ρ) is below `model.options().linearity_threshold` to an XYZ point
/// (CovarianceSlamFilter::reparameterize_landmark with J of to_point). The filter must have a kPoint3
/// model registered (set_model_for_kind(model.point_model())). Returns the number converted.
std::size_t convert_linear_landmarks(CovarianceSlamFilter& filter, const InverseDepthModel& model);

}  // namespace dvslam::estimation
