#include "dvslam/estimation/odometry_integrator.hpp"

#include "dvslam/core/se3.hpp"

namespace dvslam::estimation {

OdometryIntegrator::OdometryIntegrator(OdometryIntegratorOptions opt, const core::Pose2& start)
    : opt_(std::move(opt)), model_(MotionModelOptions{opt_.exact_arc, 0.0, 0.0}), pose_(start) {}

core::Odometry OdometryIntegrator::add(core::TimeNs t_ns, double v, double w) {
  if (last_ && t_ns > last_->t_ns) {
    Control u;
    u.v = last_->v;
    u.w = last_->w;
    u.dt = core::to_seconds(t_ns - last_->t_ns);
    u.M = Eigen::Vector2d(opt_.sigma_v * opt_.sigma_v, opt_.sigma_w * opt_.sigma_w).asDiagonal();
    Eigen::Matrix3d F_r;
    Eigen::Matrix<double, 3, 2> F_u;
    pose_ = model_.predict(pose_, u, &F_r, &F_u);
    P_ = F_r * P_ * F_r.transpose() + model_.process_noise(F_u, u.M);
  }
  last_ = Last{t_ns, v, w};
  core::Odometry m;
  m.header.stamp_ns = t_ns;
  m.header.frame_id = opt_.frame_id;
  m.child_frame_id = opt_.child_frame_id;
  m.position = Eigen::Vector3d(pose_.x, pose_.y, 0.0);
  m.orientation = core::yaw_quaternion(pose_.theta);
  // Planar covariance in (x, y, yaw); the unobserved z / roll / pitch get a large variance (ROS habit).
  const int idx[3] = {0, 1, 5};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) m.pose_covariance(idx[i], idx[j]) = P_(i, j);
  m.pose_covariance(2, 2) = m.pose_covariance(3, 3) = m.pose_covariance(4, 4) = 1e6;
  m.linear = Eigen::Vector3d(v, 0, 0);
  m.angular = Eigen::Vector3d(0, 0, w);
  m.twist_covariance(0, 0) = opt_.sigma_v * opt_.sigma_v;
  m.twist_covariance(5, 5) = opt_.sigma_w * opt_.sigma_w;
  for (int i : {1, 2, 3, 4}) m.twist_covariance(i, i) = 1e6;
  return m;
}

}  // namespace dvslam::estimation
