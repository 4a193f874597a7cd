#pragma once
/// Frame-to-frame ego-motion from the features tracked between two feature frames: the visual motion
/// prior of the pipeline when there is no wheel odometry (SlamPipelineOptions::odometry = visual) or
/// while it has dropped out.
///
/// Model (stereo reprojection, as libviso2 and ORB-SLAM's stereo tracking): a static point triangulated
/// in the previous robot frame B_{k−1} as p (covariance Σ_p, §3.2) is seen in the current rectified
/// pair at z = (u, v, d) — or at (u, v) when only the left image has it. With T = T_prev_curr (the
/// pose of B_k in B_{k−1}, SE(3): the road is not a plane, so pitch and roll are estimated too and
/// only the planar part is used), the point in the current left camera is q = T_C_B T⁻¹ p and
///     ẑ = (c_u + f_x q_x/q_z, c_v + f_y q_y/q_z, f_x b / q_z).
/// T minimizes Σ rᵢᵀ Cᵢ⁻¹ rᵢ, rᵢ = zᵢ − ẑᵢ, Cᵢ = D + J_q Σ_q J_qᵀ (D: the pixel noise of §3.2, u and
/// d correlated; Σ_q: Σ_p carried into the current camera), by Gauss–Newton on the left perturbation
/// T ← exp(δ) T, δ = (ρ, φ): p_curr = T⁻¹ p changes by Rᵀ(−ρ + [p]× φ). Huber weights on the
/// Mahalanobis distance (moving points, wrong tracks), then least squares on the correspondences
/// within `gate_chi2` alone. Covariance of δ: (Σ Jᵀ C⁻¹ J)⁻¹ over the inliers, multiplied by the reduced χ²
/// of the fit when it exceeds 1 (the variance of unit weight).
///
/// Why reprojection and not 3D–3D: registering the two triangulated clouds counts each depth error
/// twice and is biased by the non-Gaussian depth of far points (Z = f b / d); on KITTI raw 0005 its
/// path came out 2.1 % longer than the GPS/INS velocity integral, the tracker's reprojection-based
/// PnP 0.8 %.
///
/// Statistical independence: the caller passes only features whose measurements no filter update uses
/// (the pipeline excludes every track that is or was a landmark observation), so the motion prior
/// and the updates do not count the same measurement twice (OpenVINS's MSCKF / SLAM feature split).
#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "dvslam/core/options.hpp"
#include "dvslam/core/camera.hpp"
#include "dvslam/core/config.hpp"
#include "dvslam/core/error.hpp"
#include "dvslam/core/se3.hpp"

namespace dvslam::estimation {

struct VisualMotionOptions {
  std::size_t min_points{12};  ///< inliers needed for a motion
  double max_range_m{60.0};    ///< previous points farther than this (m) are not used
  int iterations{10};          ///< Gauss–Newton iterations (stops earlier when the step is tiny)
  /// Then Gauss–Newton iterations of plain least squares on the correspondences inside the gate (the
  /// set the covariance is computed over): Huber's linear zone leaves outliers a pull of √(gate/χ²).
  /// 0: the Huber solution.
  int inlier_iterations{5};
  double gate_chi2{9.21};   ///< final inliers: χ²(2) 99 % for (u, v), scaled to the dimension
  double pixel_sigma{0.5};  ///< σ of a keypoint coordinate (px), as the front-end's triangulation
  /// Multiplies the motion covariance. The residual model treats every keypoint's error as independent;
  /// on real images they are not (rectification and calibration residuals, keypoint biases shared by a
  /// surface, and the per-frame errors are autocorrelated at 0.5-0.6 over 1-3 frames): against KITTI 06's
  /// RTK ground truth the motion's NEES was 128 with 1 (3 dof; the fit's reduced χ² 0.6) and 3.3 with
  /// 36, which is the default: measured on 06, it gave KITTI raw 0005 a path within 0.3 % of the
  /// GPS/INS velocity integral. Rendered images have none of it (NEES 1.07 on office_loop with 1).
  double covariance_scale{36.0};
  bool scale_by_fit{true};  ///< multiply the covariance by the reduced χ² when it is above 1
  /// Initial guess by RANSAC (besides `initial`): rigid fits of 3 random stereo–stereo pairs, scored by
  /// the left-image reprojections within `ransac_px`; the best of them and `initial` starts the
  /// Gauss–Newton (a wrong start converges to a wrong lateral motion–yaw trade-off). 0: `initial` only.
  int ransac_iterations{100};
  double ransac_px{2.0};
  std::uint64_t ransac_seed{1};  ///< fixed: the same frames give the same motion

  /// Keys: min_points, max_range_m, iterations, gate_chi2, pixel_sigma, covariance_scale, scale_by_fit,
  /// ransac_iterations, ransac_px, ransac_seed, inlier_iterations.
  template <class V>
  void fields(V& v) {
    v("min_points", min_points, core::Range{6, 1e6});
    v("max_range_m", max_range_m, core::Range{0, 1e6, true});
    v("iterations", iterations, core::Range{1, 100});
    v("gate_chi2", gate_chi2, core::Range{0, 1e6, true});
    v("pixel_sigma", pixel_sigma, core::Range{0, 100, true});
    v("covariance_scale", covariance_scale, core::Range{0, 1e6, true});
    v("scale_by_fit", scale_by_fit);
    v("ransac_iterations", ransac_iterations, core::Range{0, 1e6});
    v("ransac_px", ransac_px, core::Range{0, 1e3, true});
    v("ransac_seed", ransac_seed);
    v("inlier_iterations", inlier_iterations, core::Range{0, 100});
  }
  void load(core::ConfigNode& n) { core::load_options(n, *this); }
};

/// One tracked feature: its point in the previous robot frame and its current observation.
struct MotionPoint {
  Eigen::Vector3d p{Eigen::Vector3d::Zero()};      ///< previous robot frame B_{k−1} (m)
  Eigen::Matrix3d C{Eigen::Matrix3d::Identity()};  ///< its covariance (m²)
  Eigen::Vector2d uv{Eigen::Vector2d::Zero()};     ///< current rectified left pixel (px)
  double disparity{0};                             ///< current disparity (px); ≤ 0: left image only
  Eigen::Vector3d q{Eigen::Vector3d::Zero()};      ///< current robot frame B_k point (m), when disparity > 0
};

struct VisualMotion {
  core::Isometry3 T_prev_curr{core::Isometry3::Identity()};  ///< B_k in B_{k−1}
  Eigen::Matrix<double, 6, 6> covariance{
      Eigen::Matrix<double, 6, 6>::Identity()};  ///< of δ = (ρ, φ), left perturbation
  /// Covariance of the planar increment (Δx, Δy, Δθ) = (t_x, t_y, yaw) of T_prev_curr (m², rad²).
  Eigen::Matrix3d planar_covariance{Eigen::Matrix3d::Identity()};
  std::size_t correspondences{0}, inliers{0};
  double reduced_chi2{0};  ///< Σ rᵀC⁻¹r / (dof − 6) over the inliers
  int iterations{0};
};

/// `rig`: the rectified left camera, the baseline and T_B_C of the current frame. `initial`: a guess
/// of T_prev_curr (the last velocity, or identity). Errors: "too_few_points" (fewer than min_points
/// usable or inliers), "degenerate" (singular normal equations).
core::Result<VisualMotion> estimate_visual_motion(const std::vector<MotionPoint>& points, const core::StereoRig& rig,
                                                  const core::Isometry3& initial,
                                                  const VisualMotionOptions& options = {});

}  // namespace dvslam::estimation
