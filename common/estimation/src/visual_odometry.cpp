#include "dvslam/estimation/visual_odometry.hpp"

#include <Eigen/Geometry>
#include <cmath>

namespace dvslam::estimation {

core::StereoRig rig_of(const core::FeatureFrame& f) {
  core::StereoRig rig;
  rig.left.fx = f.fx;
  rig.left.fy = f.fy;
  rig.left.cx = f.cx;
  rig.left.cy = f.cy;
  rig.left.width = static_cast<int>(f.image_width);
  rig.left.height = static_cast<int>(f.image_height);
  rig.baseline = f.baseline;
  rig.T_B_C = f.T_B_C;
  return rig;
}

VisualOdometry::VisualOdometry(VisualMotionOptions options, std::string frame_id, std::string child_frame_id)
    : opt_(options), frame_id_(std::move(frame_id)), child_frame_id_(std::move(child_frame_id)) {}

std::optional<core::Odometry> VisualOdometry::add(const core::FeatureFrame& f) {
  if (prev_stamp_ && f.header.stamp_ns <= *prev_stamp_) return std::nullopt;
  std::optional<core::Odometry> out;
  if (prev_stamp_) {
    const double T = core::to_seconds(f.header.stamp_ns - *prev_stamp_);
    std::vector<MotionPoint> pts;
    pts.reserve(f.features.size());
    for (const auto& feat : f.features) {
      if (feat.track_id == 0 || feat.dynamic) continue;
      const auto it = prev_.find(feat.track_id);
      if (it == prev_.end()) continue;
      MotionPoint m = it->second;
      m.uv = Eigen::Vector2d(feat.u, feat.v);
      m.disparity = feat.has_point ? feat.disparity : 0.0;
      m.q = feat.point_B;
      pts.push_back(m);
    }
    // Constant velocity: the last motion's twist over this interval.
    core::Isometry3 guess = core::Isometry3::Identity();
    if (velocity_dt_ > 0) {
      const double s = T / velocity_dt_;
      const Eigen::AngleAxisd aa(velocity_.linear());
      guess.linear() = Eigen::AngleAxisd(aa.angle() * s, aa.axis()).toRotationMatrix();
      guess.translation() = velocity_.translation() * s;
    }
    auto m = estimate_visual_motion(pts, rig_of(f), guess, opt_);
    last_.reset();
    core::Pose2 d;
    Eigen::Matrix3d Q = Eigen::Matrix3d::Zero();
    if (m) {
      last_ = *m;
      velocity_ = m->T_prev_curr;
      velocity_dt_ = T;
      d = core::to_pose2(m->T_prev_curr);
      Q = m->planar_covariance;
    } else {
      ++failures_;
      d = core::to_pose2(guess);
      Q = Eigen::Vector3d(0.25 * T * T, 0.25 * T * T, 0.04 * T * T).asDiagonal();  // 0.5 m/s, 0.2 rad/s
    }
    // Compose the increment: P ← J_r P J_rᵀ + J_d Q J_dᵀ (planar pose composition).
    const double c = std::cos(pose_.theta), s = std::sin(pose_.theta);
    Eigen::Matrix3d J_r, J_d;
    J_r << 1, 0, -s * d.x - c * d.y, 0, 1, c * d.x - s * d.y, 0, 0, 1;
    J_d << c, -s, 0, s, c, 0, 0, 0, 1;
    P_ = J_r * P_ * J_r.transpose() + J_d * Q * J_d.transpose();
    pose_ = pose_ * d;
    core::Odometry o;
    o.header = {f.header.stamp_ns, frame_id_};
    o.child_frame_id = child_frame_id_;
    o.position = Eigen::Vector3d(pose_.x, pose_.y, 0.0);
    o.orientation = core::yaw_quaternion(pose_.theta);
    const int idx[3] = {0, 1, 5};
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) o.pose_covariance(idx[i], idx[j]) = P_(i, j);
    o.pose_covariance(2, 2) = o.pose_covariance(3, 3) = o.pose_covariance(4, 4) = 1e6;
    o.linear = Eigen::Vector3d(d.x / T, d.y / T, 0);
    o.angular = Eigen::Vector3d(0, 0, d.theta / T);
    o.twist_covariance(0, 0) = Q(0, 0) / (T * T);
    o.twist_covariance(1, 1) = Q(1, 1) / (T * T);
    o.twist_covariance(5, 5) = Q(2, 2) / (T * T);
    for (int i : {2, 3, 4}) o.twist_covariance(i, i) = 1e6;
    out = o;
  }
  prev_.clear();
  for (const auto& feat : f.features) {
    if (feat.track_id == 0 || feat.dynamic || !feat.has_point || !feat.point_B.allFinite() || !feat.cov_B.allFinite())
      continue;
    MotionPoint m;
    m.p = feat.point_B;
    m.C = feat.cov_B + Eigen::Matrix3d::Identity() * 1e-6;
    prev_[feat.track_id] = m;
  }
  prev_stamp_ = f.header.stamp_ns;
  return out;
}

}  // namespace dvslam::estimation
