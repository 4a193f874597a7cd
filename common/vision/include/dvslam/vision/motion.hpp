#pragma once
/// Relative camera pose from 3D–2D correspondences: PnP inside RANSAC (OpenCV solvePnPRansac) followed
/// by a Levenberg–Marquardt refinement on the inliers. Used for the real-data relative-pose check and
/// the ego-motion consensus of §8.
#include <Eigen/Core>
#include <vector>

#include "dvslam/core/camera.hpp"
#include "dvslam/core/config.hpp"
#include "dvslam/core/error.hpp"

namespace dvslam::vision {

struct PnpOptions {
  double reprojection_px{2.0};  ///< RANSAC inlier threshold (px)
  int iterations{300};
  double confidence{0.999};
  int min_inliers{12};
  bool refine{true};  ///< LM refinement on the inliers
  void load(core::ConfigNode& n);
};

struct PnpResult {
  /// Reference camera frame in the current one: x_cur = T_cur_ref x_ref (m).
  core::Isometry3 T_cur_ref{core::Isometry3::Identity()};
  std::vector<int> inliers;  ///< indices into the correspondences
  double rms_px{0};          ///< reprojection RMS over the inliers
};

/// points_ref: 3D points in the reference camera frame (m); pixels_cur: their undistorted pixels in
/// the current image of `camera` (its distortion is ignored). Errors: "too_few_points", "no_consensus".
core::Result<PnpResult> solve_pnp_ransac(const std::vector<Eigen::Vector3d>& points_ref,
                                         const std::vector<Eigen::Vector2d>& pixels_cur,
                                         const core::PinholeCamera& camera, const PnpOptions& options = {});

}  // namespace dvslam::vision
