#pragma once
/// The robot frame of a camera whose mounting is not calibrated (e.g. KITTI odometry: no extrinsics):
/// the road seen by the stereo pair gives it. A plane is fitted (RANSAC + least squares) to the
/// triangulated points below the camera; the robot frame B then has its origin on the plane below
/// the optical centre, z up along the plane's normal, x along the optical axis projected onto the
/// plane (ALGORITHMS.md §1: B x forward, y left, z up). For a ground robot the plane is the one its
/// motion is planar in, which is what the SE(2) state needs.
#include <Eigen/Core>
#include <cstdint>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "dvslam/core/config.hpp"
#include "dvslam/core/error.hpp"
#include "dvslam/core/se3.hpp"
#include "dvslam/vision/calibration.hpp"

namespace dvslam::vision {

struct GroundPlaneOptions {
  double min_below_m{0.8};  ///< candidate points lie at least this far below the optical centre (y_C, m)
  double min_range_m{3.0};  ///< ... and between these depths (z_C, m)
  double max_range_m{25.0};
  double max_lateral_m{8.0};  ///< ... and within this |x_C| (m)
  double inlier_m{0.05};      ///< RANSAC inlier distance to the plane (m)
  int iterations{500};
  std::size_t min_inliers{40};
  double max_tilt_rad{0.35};  ///< the normal must lie within this angle of the camera's "up" (−y_C)
  std::uint64_t seed{1};      ///< RANSAC sampling (deterministic)
  void load(core::ConfigNode& n);
};

struct GroundPlane {
  Eigen::Vector3d normal_C{0, -1, 0};  ///< unit normal pointing up, in the camera frame
  double height_m{0};                  ///< distance of the optical centre above the plane (m)
  std::size_t candidates{0}, inliers{0};
  double rms_m{0};  ///< inlier distances to the plane (m)
  /// The camera in the robot frame on the plane (B: origin below the camera, z = normal, x = optical
  /// axis projected).
  core::Isometry3 T_B_C{core::Isometry3::Identity()};
};

/// Points in the camera frame (m). Errors: "too_few_points", "no_plane" (no plane with min_inliers
/// within max_tilt_rad of the camera's up).
core::Result<GroundPlane> fit_ground_plane(const std::vector<Eigen::Vector3d>& points_C,
                                           const GroundPlaneOptions& options = {});

/// The robot frame on a plane (normal up in C, camera `height` above it): see GroundPlane::T_B_C.
core::Isometry3 body_frame_on_plane(const Eigen::Vector3d& normal_C, double height_m);

/// Triangulates a stereo pair of `calibration` densely (semi-global matching, a point every 3 px of the
/// image below the principal point: the road is nearly textureless for a keypoint detector) and fits
/// the ground plane to it. The plane is in the rectified left camera's frame (for a rectifying
/// calibration the raw left camera is T_B_L = T_B_C · R1). Errors: "bad_image", fit_ground_plane's.
core::Result<GroundPlane> estimate_ground_plane(const StereoCalibration& calibration, const cv::Mat& left,
                                                const cv::Mat& right, const GroundPlaneOptions& options = {});

/// The camera's mounting for a sequence that may or may not calibrate it: `T_C_body` (a calibrated
/// body frame in the camera, e.g. KITTI raw's OXTS/IMU frame) if given and `use_body`, else the ground
/// plane of the pair. `how` (optional) says which, with the plane's figures. Errors: estimate_ground_plane's.
core::Result<core::Isometry3> camera_mounting(const StereoCalibration& calibration,
                                              const std::optional<core::Isometry3>& T_C_body, bool use_body,
                                              const cv::Mat& left, const cv::Mat& right,
                                              const GroundPlaneOptions& options, std::string* how = nullptr);

}  // namespace dvslam::vision
