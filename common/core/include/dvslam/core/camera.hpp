#pragma once
/// Camera models (ALGORITHMS.md §1, §3.2): pinhole + radial-tangential ("plumb_bob") distortion, and a
/// rectified stereo rig mounted on a planar robot (the thesis's "2.5D camera model").
#include <Eigen/Core>
#include <optional>

#include "dvslam/core/se3.hpp"

namespace dvslam::core {

/// Radial-tangential distortion coefficients (OpenCV / ROS plumb_bob order: k1 k2 p1 p2 k3).
struct RadTan {
  double k1{0}, k2{0}, p1{0}, p2{0}, k3{0};
  bool is_zero() const { return k1 == 0 && k2 == 0 && p1 == 0 && p2 == 0 && k3 == 0; }
};

/// Pinhole camera with optional radial-tangential distortion. Pixels (u, v): u right, v down.
struct PinholeCamera {
  int width{640};   ///< px
  int height{480};  ///< px
  double fx{500}, fy{500};  ///< focal lengths (px)
  double cx{319.5}, cy{239.5};  ///< principal point (px)
  RadTan distortion;

  /// Normalized image coordinates (x/z, y/z) → distorted normalized coordinates.
  Eigen::Vector2d distort(const Eigen::Vector2d& xn) const;
  /// Inverse of distort by fixed-point iteration (converges for the mild distortion of real lenses).
  Eigen::Vector2d undistort(const Eigen::Vector2d& xd) const;

  /// Project a point in the camera frame C (z forward). Empty if behind the camera.
  std::optional<Eigen::Vector2d> project(const Eigen::Vector3d& p_C) const;
  /// Pixel → unit ray in C (undistorting first).
  Eigen::Vector3d unproject(const Eigen::Vector2d& uv) const;
  bool in_image(const Eigen::Vector2d& uv, double border = 0.0) const {
    return uv.x() >= border && uv.y() >= border && uv.x() <= width - 1 - border && uv.y() <= height - 1 - border;
  }
  Eigen::Matrix3d K() const {
    return (Eigen::Matrix3d() << fx, 0, cx, 0, fy, cy, 0, 0, 1).finished();
  }
  /// Throws std::invalid_argument when the parameters are unusable (non-positive focal, size, NaN).
  void validate() const;
};

/// A rectified stereo rig: left camera intrinsics (shared by the right after rectification), baseline
/// along +x of C, and the left camera's pose on the robot T_B_C.
struct StereoRig {
  PinholeCamera left;       ///< rectified left camera (no distortion after rectification)
  double baseline{0.12};    ///< m, right camera at +baseline along x of C
  Isometry3 T_B_C{Isometry3::Identity()};  ///< left camera in the robot frame B

  /// Project a camera-frame point into both images: (u_L, v, u_R). Empty if behind.
  std::optional<Eigen::Vector3d> project_stereo(const Eigen::Vector3d& p_C) const;
  /// Triangulate a rectified match (§3.2): (u, v, d) → point in C. Empty if d ≤ 0.
  std::optional<Eigen::Vector3d> triangulate(double u, double v, double d) const;
  void validate() const;
};

}  // namespace dvslam::core
