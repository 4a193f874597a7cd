#pragma once
/// Stereo matching on a rectified pair and triangulation with its covariance (ALGORITHMS.md §3.2).
///
/// Frames: C = rectified left camera (z forward, x right, y down), B = robot frame (core::StereoRig::T_B_C).
#include <opencv2/core.hpp>

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "dvslam/core/camera.hpp"
#include "dvslam/core/config.hpp"
#include "dvslam/vision/surf.hpp"

namespace dvslam::vision {

struct StereoMatchOptions {
  double row_band_px{1.5};      ///< |v_L − v_R| ≤ band (px): rectification residual + keypoint noise
  double min_disparity{1.0};    ///< px (§3.2 default)
  double max_disparity{160.0};  ///< px
  double ratio{0.8};            ///< Lowe ratio among the candidates in the band
  double max_distance{0.6};     ///< absolute descriptor L2 gate (unit-norm descriptors)
  double max_scale_ratio{1.5};  ///< SURF scales of a pair must agree within this factor
  bool check_laplacian{true};
  bool left_right_check{true};  ///< the right feature's best left candidate must be the same feature
  /// Sub-pixel disparity (YAML `subpixel: patch | keypoint`): kPatch = parabola fit of a ZNCC cost
  /// along the row around the keypoint disparity; kKeypoint = difference of the interpolated SURF
  /// positions.
  enum class SubPixel { kPatch, kKeypoint };
  SubPixel subpixel{SubPixel::kPatch};
  int patch_radius{5};   ///< (2r+1)² patch for "patch" (11×11: see stereo.cpp)
  int patch_search{2};   ///< ± integer disparities searched around the keypoint disparity
  double min_zncc{0.7};  ///< below, the patch fit fails (see require_refinement)
  /// Drop matches whose patch fit failed (low ZNCC, minimum on the search border, textureless or at the
  /// image border) instead of keeping their keypoint disparity. On the KITTI seq 00 pair, 35 % of such
  /// matches were > 3 px off the reference disparity against 2 % of the refined ones.
  bool require_refinement{true};

  void load(core::ConfigNode& n);
};

struct StereoMatch {
  int left{-1};         ///< index into the left FeatureSet
  int right{-1};        ///< index into the right FeatureSet
  double u{0}, v{0};    ///< left rectified pixel (px)
  double disparity{0};  ///< u_L − u_R (px), sub-pixel
  float distance{0};    ///< descriptor L2
  bool refined{false};  ///< disparity from the patch fit (else from the keypoints)
};

/// Matches left↔right features of a rectified pair inside the row band and the disparity range.
/// `left_image`/`right_image` (rectified 8-bit gray) are needed for subpixel = "patch"; without them
/// the keypoint disparity is used. Sorted by left index.
std::vector<StereoMatch> match_stereo(const FeatureSet& left, const FeatureSet& right,
                                      const StereoMatchOptions& options, const cv::Mat& left_image = cv::Mat(),
                                      const cv::Mat& right_image = cv::Mat());

/// Sub-pixel disparity at left pixel (u, v) by a parabola through the ZNCC cost 1 − ρ at the best
/// integer disparity in [d0 − search, d0 + search] and its two neighbours. Empty when the patch leaves
/// an image, the best ρ < min_zncc or the minimum lies on the search border.
std::optional<double> refine_disparity(const cv::Mat& left, const cv::Mat& right, double u, double v, double d0,
                                       int radius, int search, double min_zncc);

struct TriangulationOptions {
  double pixel_sigma{0.5};    ///< σ_px of a keypoint coordinate in either image (px)
  double min_disparity{1.0};  ///< px; below is rejected (§3.2)
  double max_range{40.0};     ///< m; points with Z beyond are rejected (§3.2)
  void load(core::ConfigNode& n);
};

/// A triangulated stereo point with its first-order covariance.
struct StereoPoint {
  Eigen::Vector3d p_C{Eigen::Vector3d::Zero()};    ///< m, rectified left camera
  Eigen::Matrix3d cov_C{Eigen::Matrix3d::Zero()};  ///< m²
  Eigen::Vector3d p_B{Eigen::Vector3d::Zero()};    ///< m, robot frame: R_BC p_C + t_BC
  Eigen::Matrix3d cov_B{Eigen::Matrix3d::Zero()};  ///< m², R_BC Σ_C R_BCᵀ
};

/// J = ∂(X, Y, Z)/∂(u, v, d) of §3.2 (with fx/fy kept distinct: Y = (v − c_v)(f_x/f_y) b/d).
Eigen::Matrix3d triangulation_jacobian(const core::StereoRig& rig, double u, double v, double d);
/// Σ_in of (u_L, v, d) for independent pixel noise σ in both images: σ² [[1,0,1],[0,1,0],[1,0,2]].
Eigen::Matrix3d stereo_input_covariance(double pixel_sigma);
/// §3.2: empty for d < min_disparity, Z > max_range or non-finite input.
std::optional<StereoPoint> triangulate_stereo(const core::StereoRig& rig, double u, double v, double d,
                                              const TriangulationOptions& options = {});

}  // namespace dvslam::vision
