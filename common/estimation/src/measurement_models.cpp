#include "dvslam/estimation/measurement_models.hpp"

#include <cmath>

#include <Eigen/Cholesky>

namespace dvslam::estimation {

std::optional<VecX6> StereoPointModel::predict(const core::Pose2& r, const VecX6& m, MatX3* J_z_r, MatX6* J_z_m) const {
  if (m.size() != 3) return std::nullopt;
  const double c = std::cos(r.theta), s = std::sin(r.theta);
  const double dx = m(0) - r.x, dy = m(1) - r.y;
  VecX6 z(3);
  z << c * dx + s * dy, -s * dx + c * dy, m(2);
  if (J_z_r) {
    J_z_r->resize(3, 3);
    *J_z_r << -c, -s, z(1),  //
        s, -c, -z(0),        //
        0, 0, 0;
  }
  if (J_z_m) {
    J_z_m->resize(3, 3);
    *J_z_m << c, s, 0,  //
        -s, c, 0,       //
        0, 0, 1;
  }
  return z;
}

std::optional<LandmarkInit> StereoPointModel::initialize(const core::Pose2& r, const Observation& obs) const {
  if (obs.z.size() != 3 || !obs.z.allFinite()) return std::nullopt;
  const double c = std::cos(r.theta), s = std::sin(r.theta);
  const auto& z = obs.z;
  LandmarkInit init;
  init.m.resize(3);
  init.m << r.x + c * z(0) - s * z(1), r.y + s * z(0) + c * z(1), z(2);
  init.G_r.resize(3, 3);
  init.G_r << 1, 0, -s * z(0) - c * z(1),  //
      0, 1, c * z(0) - s * z(1),           //
      0, 0, 0;
  init.G_z.resize(3, 3);
  init.G_z << c, -s, 0,  //
      s, c, 0,           //
      0, 0, 1;
  init.P_extra = MatX6::Zero(3, 3);
  return init;
}

std::optional<VecX6> RangeBearingModel::predict(const core::Pose2& r, const VecX6& m, MatX3* J_z_r, MatX6* J_z_m) const {
  if (m.size() != 2) return std::nullopt;
  const double dx = m(0) - r.x, dy = m(1) - r.y;
  const double q = dx * dx + dy * dy;
  if (q < min_range_ * min_range_) return std::nullopt;
  const double sq = std::sqrt(q);
  VecX6 z(2);
  z << sq, core::wrap_angle(std::atan2(dy, dx) - r.theta);
  if (J_z_r) {
    J_z_r->resize(2, 3);
    *J_z_r << -dx / sq, -dy / sq, 0,  //
        dy / q, -dx / q, -1;
  }
  if (J_z_m) {
    J_z_m->resize(2, 2);
    *J_z_m << dx / sq, dy / sq,  //
        -dy / q, dx / q;
  }
  return z;
}

VecX6 RangeBearingModel::residual(const VecX6& z, const VecX6& z_hat) const {
  VecX6 e = z - z_hat;
  if (e.size() == 2) e(1) = core::wrap_angle(e(1));
  return e;
}

std::optional<LandmarkInit> RangeBearingModel::initialize(const core::Pose2& r, const Observation& obs) const {
  if (obs.z.size() != 2 || !obs.z.allFinite() || obs.z(0) < min_range_) return std::nullopt;
  if (obs.z(0) > max_init_range_) return std::nullopt;  // too far to place a landmark from (still updates)
  const double rho = obs.z(0), a = r.theta + obs.z(1);
  const double c = std::cos(a), s = std::sin(a);
  LandmarkInit init;
  init.m.resize(2);
  init.m << r.x + rho * c, r.y + rho * s;
  init.G_r.resize(2, 3);
  init.G_r << 1, 0, -rho * s,  //
      0, 1, rho * c;
  init.G_z.resize(2, 2);
  init.G_z << c, -rho * s,  //
      s, rho * c;
  init.P_extra = MatX6::Zero(2, 2);
  return init;
}

Eigen::Matrix<double, Eigen::Dynamic, 3, 0, 9, 3> unobservable_directions(const core::Pose2& r, LandmarkKind kind,
                                                                         const VecX6& m) {
  const int d = landmark_dim(kind);
  Eigen::Matrix<double, Eigen::Dynamic, 3, 0, 9, 3> U = Eigen::Matrix<double, Eigen::Dynamic, 3, 0, 9, 3>::Zero(3 + d, 3);
  U.topRows<3>() << 1, 0, -r.y,  //
      0, 1, r.x,                 //
      0, 0, 1;
  if (m.size() != d || d < 2) return U;
  // Point (x, y[, z]) or inverse-depth anchor (x0, y0, z0): translated and rotated about z.
  U(3, 0) = 1.0;
  U(4, 1) = 1.0;
  U(3, 2) = -m(1);
  U(4, 2) = m(0);
  if (kind == LandmarkKind::kInverseDepth) U(3 + 3, 2) = 1.0;  // the ray's azimuth θa turns with W
  return U;
}

void constrain_to_observability(const core::Pose2& r, LandmarkKind kind, const VecX6& m, MatX3& H_r, MatX6& H_m) {
  const auto U = unobservable_directions(r, kind, m);
  const int d = landmark_dim(kind);
  if (H_m.cols() != d || H_r.rows() != H_m.rows()) return;
  // H U (UᵀU)⁻¹ Uᵀ, with UᵀU 3×3 (U has full column rank: its top block is invertible).
  const Eigen::Matrix3d UtU = U.transpose() * U;
  const Eigen::Matrix<double, Eigen::Dynamic, 3, 0, 6, 3> HU = H_r * U.topRows<3>() + H_m * U.bottomRows(d);
  const Eigen::Matrix<double, Eigen::Dynamic, 3, 0, 6, 3> K = UtU.ldlt().solve(HU.transpose()).transpose();
  H_r -= K * U.topRows<3>().transpose();
  H_m -= K * U.bottomRows(d).transpose();
}

}  // namespace dvslam::estimation
