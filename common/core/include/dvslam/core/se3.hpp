#pragma once
/// 3D rigid transforms (Eigen::Isometry3d) and their planar embedding: a 3D camera on a planar robot.
#include <Eigen/Geometry>

#include "dvslam/core/pose2.hpp"

namespace dvslam::core {

using Isometry3 = Eigen::Isometry3d;

/// R_z(θ): rotation about +z.
inline Eigen::Matrix3d rot_z(double theta) { return Eigen::AngleAxisd(theta, Eigen::Vector3d::UnitZ()).toRotationMatrix(); }

/// The planar pose as a 3D transform T_W_B (z = 0, rotation about z).
inline Isometry3 to_isometry(const Pose2& r) {
  Isometry3 T = Isometry3::Identity();
  T.linear() = rot_z(r.theta);
  T.translation() = Eigen::Vector3d(r.x, r.y, 0.0);
  return T;
}

/// Yaw of a rotation (rotation about z of the projected x axis).
inline double yaw_of(const Eigen::Matrix3d& R) { return std::atan2(R(1, 0), R(0, 0)); }

/// Project a 3D transform onto the plane: (x, y, yaw).
inline Pose2 to_pose2(const Isometry3& T) { return {T.translation().x(), T.translation().y(), yaw_of(T.linear())}; }

/// Quaternion of a yaw angle.
inline Eigen::Quaterniond yaw_quaternion(double theta) { return Eigen::Quaterniond(Eigen::AngleAxisd(theta, Eigen::Vector3d::UnitZ())); }

/// Build T from a translation and a (not necessarily normalized) quaternion.
inline Isometry3 make_isometry(const Eigen::Vector3d& t, const Eigen::Quaterniond& q) {
  Isometry3 T = Isometry3::Identity();
  T.linear() = q.normalized().toRotationMatrix();
  T.translation() = t;
  return T;
}

/// The standard optical-frame rotation R_B_C for a forward-looking camera on a robot (B: x forward,
/// y left, z up; C: z forward, x right, y down).
inline Eigen::Matrix3d R_B_C_forward() {
  Eigen::Matrix3d R;
  R << 0, 0, 1,  //
      -1, 0, 0,  //
      0, -1, 0;
  return R;
}

}  // namespace dvslam::core
