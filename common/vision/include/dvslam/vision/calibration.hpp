#pragma once
/// Stereo calibration files and rectification (ALGORITHMS.md §1, §3.2).
///
/// Frames: L / R = the raw left / right camera frames (z forward, x right, y down); B = the robot (body)
/// frame; the rectified left camera frame is what core::StereoRig::T_B_C refers to.
/// Files: the project's own YAML (read_stereo_yaml / write_stereo_yaml). The public datasets' files
/// (EuRoC sensor.yaml, KITTI calib.txt and the pyslam one-liner) and the reader that picks the format
/// (load_stereo_calibration) are in common/datasets: dvslam/datasets/stereo_calibration.hpp.
#include <opencv2/core.hpp>

#include <optional>
#include <string>
#include <vector>

#include "dvslam/core/camera.hpp"
#include "dvslam/core/config.hpp"
#include "dvslam/core/error.hpp"

namespace dvslam::vision {

/// A raw (possibly unrectified) stereo calibration.
struct StereoCalibration {
  core::PinholeCamera left;   ///< raw left intrinsics + distortion (and image size)
  core::PinholeCamera right;  ///< raw right intrinsics + distortion
  /// Right camera from left: x_R = T_R_L x_L (m) — OpenCV stereoRectify's (R, T).
  core::Isometry3 T_R_L{core::Isometry3::Identity()};
  /// Left camera in the robot frame B (m).
  core::Isometry3 T_B_L{core::Isometry3::Identity()};
  /// The images are already rectified (KITTI): no remapping; left/right share the intrinsics and
  /// T_R_L is a pure −baseline translation along x.
  bool rectified{false};
  std::string source;  ///< where it was read from (for messages)

  double baseline() const { return T_R_L.translation().norm(); }  ///< m
  /// Error "bad_calibration" when unusable (non-positive focal, non-rotation, zero baseline, NaN).
  core::Status check() const;
};

/// The project's YAML:
///   dvslam_stereo_calibration: 1
///   width: 752            # px
///   height: 480
///   rectified: false
///   left:  {fx: …, fy: …, cx: …, cy: …, distortion: [k1, k2, p1, p2, k3]}
///   right: {fx: …, fy: …, cx: …, cy: …, distortion: [k1, k2, p1, p2, k3]}
///   T_R_L: [12 numbers, row-major 3×4: x_R = R x_L + t, m]
///   T_B_L: [12 numbers, row-major 3×4: the left camera in the robot frame, m]
/// Unknown keys are errors.
core::Result<StereoCalibration> read_stereo_yaml(const std::string& path);
core::Status write_stereo_yaml(const StereoCalibration& calib, const std::string& path);

/// Helpers of the calibration readers (here and in common/datasets):
/// 12 numbers (3×4, row-major) or 16 (4×4, last row 0 0 0 1) → Isometry3; empty if malformed or not finite.
std::optional<core::Isometry3> isometry_from_row_major(const std::vector<double>& v);
/// Re-orthonormalize a rotation read with limited printed precision (nearest rotation by SVD).
Eigen::Matrix3d nearest_rotation(const Eigen::Matrix3d& R);

/// The calibration of an already rectified rig (a rendered world's, KITTI's): both cameras the left's
/// intrinsics, the right `baseline` to the right (T_R_L = −baseline along x), T_B_L = the rig's mounting.
StereoCalibration rectified_calibration(const core::StereoRig& rig, const std::string& source);

struct RectifyOptions {
  /// cv::stereoRectify free scaling: 0 = only valid pixels (zoomed), 1 = all source pixels kept.
  double alpha{0.0};
  void load(core::ConfigNode& n);
};

/// Rectification computed once (cv::stereoRectify + cv::initUndistortRectifyMap, fixed-point maps),
/// then applied per frame with cv::remap. For an already rectified calibration it is the identity.
class StereoRectifier {
 public:
  /// Throws std::invalid_argument for an unusable calibration or a vertical rig.
  explicit StereoRectifier(const StereoCalibration& calib, RectifyOptions options = {});

  /// The rectified rig: left intrinsics from P1, baseline = −P2(0,3)/P2(0,0), T_B_C = T_B_L · R1ᵀ.
  const core::StereoRig& rig() const { return rig_; }
  bool is_identity() const { return identity_; }
  const StereoCalibration& calibration() const { return calib_; }

  /// Rectify a raw pair (8-bit, the calibration's size); outputs may share nothing with the inputs.
  /// For the identity rectifier the outputs are shallow copies of the inputs.
  core::Status rectify(const cv::Mat& left, const cv::Mat& right, cv::Mat& left_out, cv::Mat& right_out) const;
  /// The left image alone (monocular use); same rules as rectify().
  core::Status rectify_left(const cv::Mat& left, cv::Mat& left_out) const;
  /// A raw left / right pixel in the rectified image (undistort + rotate + project with P1 / P2).
  Eigen::Vector2d rectify_left_point(const Eigen::Vector2d& uv_raw) const;
  Eigen::Vector2d rectify_right_point(const Eigen::Vector2d& uv_raw) const;

  /// R1, R2 (rectified from raw rotations), P1, P2 (3×4), CV_64F.
  const cv::Mat& R1() const { return R1_; }
  const cv::Mat& R2() const { return R2_; }
  const cv::Mat& P1() const { return P1_; }
  const cv::Mat& P2() const { return P2_; }

 private:
  StereoCalibration calib_;
  core::StereoRig rig_;
  bool identity_{false};
  cv::Mat R1_, R2_, P1_, P2_;
  cv::Mat map_l1_, map_l2_, map_r1_, map_r2_;
};

}  // namespace dvslam::vision
