#include "dvslam/estimation/motion_model.hpp"

#include <cmath>

namespace dvslam::estimation {

core::Pose2 UnicycleModel::predict(const core::Pose2& r, const Control& u, Eigen::Matrix3d* F_r,
                                   Eigen::Matrix<double, 3, 2>* F_u) const {
  const double T = u.dt, v = u.v, w = u.w, th = r.theta;
  const double c = std::cos(th), s = std::sin(th);
  if (u.vy != 0.0) {
    // With a lateral velocity (visual motion): Euler form of the body velocity (v, vy).
    const double vy = u.vy;
    if (F_r) *F_r << 1, 0, -T * (v * s + vy * c), 0, 1, T * (v * c - vy * s), 0, 0, 1;
    if (F_u) *F_u << T * c, 0, T * s, 0, 0, T;
    return {r.x + T * (v * c - vy * s), r.y + T * (v * s + vy * c), th + T * w};
  }
  if (!opt_.exact_arc || std::abs(w * T) < 1e-9) {
    // Euler form (§2): also the limit of the arc form for ω → 0.
    if (F_r) *F_r << 1, 0, -T * v * s, 0, 1, T * v * c, 0, 0, 1;
    if (F_u) *F_u << T * c, 0, T * s, 0, 0, T;
    return {r.x + T * v * c, r.y + T * v * s, th + T * w};
  }
  // Exact arc (PR table 5.3): x' = x − v/ω sin θ + v/ω sin(θ + ωT), y' = y + v/ω cos θ − v/ω cos(θ + ωT).
  const double th2 = th + w * T;
  const double c2 = std::cos(th2), s2 = std::sin(th2);
  const double q = v / w;
  if (F_r) *F_r << 1, 0, q * (-c + c2), 0, 1, q * (-s + s2), 0, 0, 1;
  if (F_u) {
    *F_u << (-s + s2) / w, v * (s - s2) / (w * w) + q * c2 * T,  //
        (c - c2) / w, -v * (c - c2) / (w * w) + q * s2 * T,       //
        0, T;
  }
  return {r.x - q * s + q * s2, r.y + q * c - q * c2, th2};
}

Eigen::Matrix3d UnicycleModel::process_noise(const Eigen::Matrix<double, 3, 2>& F_u, const Eigen::Matrix2d& M) const {
  Eigen::Matrix3d Q = F_u * M * F_u.transpose();
  Q(0, 0) += opt_.q_floor_xy;
  Q(1, 1) += opt_.q_floor_xy;
  Q(2, 2) += opt_.q_floor_theta;
  return Q;
}

Eigen::Matrix3d UnicycleModel::process_noise(const Eigen::Matrix<double, 3, 2>& F_u, const Control& u, double theta) const {
  Eigen::Matrix3d Q = process_noise(F_u, u.M);
  if (u.var_vy > 0.0) {
    const Eigen::Vector3d F_vy(-u.dt * std::sin(theta), u.dt * std::cos(theta), 0.0);
    Q += u.var_vy * F_vy * F_vy.transpose();
  }
  return Q;
}

}  // namespace dvslam::estimation
