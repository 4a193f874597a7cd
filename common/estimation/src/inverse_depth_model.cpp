// Monocular pixel models and the inverse-depth → XYZ conversion (ALGORITHMS.md §4.2).
#include "dvslam/estimation/inverse_depth_model.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>
#include <vector>

#include "dvslam/estimation/covariance_filter.hpp"

namespace dvslam::estimation {
namespace {

/// ∂(u, v)/∂h_C of u = cu + fu hx/hz, v = cv + fv hy/hz.
Eigen::Matrix<double, 2, 3> projection_jacobian(const core::PinholeCamera& c, const Eigen::Vector3d& h) {
  Eigen::Matrix<double, 2, 3> J;
  const double iz = 1.0 / h.z();
  J << c.fx * iz, 0, -c.fx * h.x() * iz * iz,  //
      0, c.fy * iz, -c.fy * h.y() * iz * iz;
  return J;
}

VecX6 project(const core::PinholeCamera& c, const Eigen::Vector3d& h) {
  VecX6 z(2);
  z << c.cx + c.fx * h.x() / h.z(), c.cy + c.fy * h.y() / h.z();
  return z;
}

/// ∂(R_z(θ)ᵀ w)/∂θ = (q_y, −q_x, 0) with q = R_z(θ)ᵀ w.
Eigen::Vector3d d_rotT_dtheta(const Eigen::Vector3d& q) { return {q.y(), -q.x(), 0.0}; }

/// The camera-frame vector h_C of a world vector w given in W (robot at r), and the robot-pose
/// Jacobian of R_CW w for fixed w (only θ moves it).
struct CameraRotation {
  Eigen::Matrix3d R_CB, R_BW;
  explicit CameraRotation(const core::Isometry3& T_B_C, double theta)
      : R_CB(T_B_C.linear().transpose()), R_BW(core::rot_z(theta).transpose()) {}
  Eigen::Matrix3d R_CW() const { return R_CB * R_BW; }
};

void check_camera(const core::PinholeCamera& c) {
  c.validate();
  if (!c.distortion.is_zero())
    throw std::invalid_argument("monocular pixel model: the camera must be undistorted (rectified pixels)");
}

}  // namespace

InverseDepthModel::InverseDepthModel(core::PinholeCamera camera, core::Isometry3 T_B_C, InverseDepthOptions options)
    : camera_(std::move(camera)), T_B_C_(T_B_C), opt_(options) {
  check_camera(camera_);
  if (!T_B_C_.matrix().allFinite()) throw std::invalid_argument("InverseDepthModel: non-finite T_B_C");
  if (!(opt_.rho0 > 0) || !(opt_.sigma_rho > 0) || !(opt_.min_depth >= 0) || !(opt_.linearity_threshold > 0))
    throw std::invalid_argument("InverseDepthModel: rho0, sigma_rho, linearity_threshold must be > 0, min_depth ≥ 0");
}

core::Isometry3 InverseDepthModel::T_W_C(const core::Pose2& r) const { return core::to_isometry(r) * T_B_C_; }

Eigen::Vector3d InverseDepthModel::direction(double th, double ph, Eigen::Vector3d* dth, Eigen::Vector3d* dph) {
  const double ct = std::cos(th), st = std::sin(th), cp = std::cos(ph), sp = std::sin(ph);
  if (dth) *dth = Eigen::Vector3d(-cp * st, cp * ct, 0.0);
  if (dph) *dph = Eigen::Vector3d(-sp * ct, -sp * st, cp);
  return {cp * ct, cp * st, sp};
}

Eigen::Vector3d InverseDepthModel::to_point(const VecX6& y, Eigen::Matrix<double, 3, 6>* J) {
  Eigen::Vector3d dth, dph;
  const Eigen::Vector3d m = direction(y(3), y(4), &dth, &dph);
  const double rho = y(5);
  if (J) {
    J->setZero();
    J->leftCols<3>().setIdentity();
    J->col(3) = dth / rho;
    J->col(4) = dph / rho;
    J->col(5) = -m / (rho * rho);
  }
  return y.head<3>() + m / rho;
}

std::optional<VecX6> InverseDepthModel::predict(const core::Pose2& r, const VecX6& y, MatX3* J_z_r, MatX6* J_z_m) const {
  if (y.size() != 6 || !y.allFinite() || !r.is_finite()) return std::nullopt;
  const double rho = y(5);
  Eigen::Vector3d dth, dph;
  const Eigen::Vector3d m = direction(y(3), y(4), &dth, &dph);
  const CameraRotation cr(T_B_C_, r.theta);
  const Eigen::Matrix3d R_CW = cr.R_CW();
  const Eigen::Vector3d t_WC = T_W_C(r).translation();
  const Eigen::Vector3d d = y.head<3>() - t_WC;  // anchor − camera centre (W)
  const Eigen::Vector3d h = R_CW * (rho * d + m);
  if (!(h.z() > 1e-9 * h.norm()) || (rho > 0 && h.z() < rho * opt_.min_depth)) return std::nullopt;
  const Eigen::Matrix<double, 2, 3> Jp = projection_jacobian(camera_, h);
  if (J_z_m) {
    Eigen::Matrix<double, 3, 6> Jh;
    Jh.leftCols<3>() = rho * R_CW;
    Jh.col(3) = R_CW * dth;
    Jh.col(4) = R_CW * dph;
    Jh.col(5) = R_CW * d;
    *J_z_m = Jp * Jh;
  }
  if (J_z_r) {
    // h = R_CB (R_z(θ)ᵀ w − ρ t_BC), w = ρ (p0 − (x, y, 0)) + m: ∂h/∂(x, y) = −ρ R_CW e_x,y and
    // ∂h/∂θ = R_CB ∂(R_z(θ)ᵀ w)/∂θ.
    const Eigen::Vector3d w = rho * (y.head<3>() - Eigen::Vector3d(r.x, r.y, 0.0)) + m;
    Eigen::Matrix3d Jh;
    Jh.col(0) = -rho * R_CW.col(0);
    Jh.col(1) = -rho * R_CW.col(1);
    Jh.col(2) = cr.R_CB * d_rotT_dtheta(cr.R_BW * w);
    *J_z_r = Jp * Jh;
  }
  return project(camera_, h);
}

std::optional<LandmarkInit> InverseDepthModel::initialize(const core::Pose2& r, const Observation& obs) const {
  if (obs.z.size() != 2 || !obs.z.allFinite() || !r.is_finite()) return std::nullopt;
  const core::Isometry3 T = T_W_C(r);
  const Eigen::Matrix3d R_WC = T.linear();
  const Eigen::Vector3d hc((obs.z(0) - camera_.cx) / camera_.fx, (obs.z(1) - camera_.cy) / camera_.fy, 1.0);
  const Eigen::Vector3d hw = R_WC * hc;
  const double rxy2 = hw.x() * hw.x() + hw.y() * hw.y(), rxy = std::sqrt(rxy2), n2 = rxy2 + hw.z() * hw.z();
  if (!(rxy > 1e-9)) return std::nullopt;  // a vertical ray: azimuth undefined
  LandmarkInit init;
  init.m.resize(6);
  init.m << T.translation(), std::atan2(hw.y(), hw.x()), std::atan2(hw.z(), rxy), opt_.rho0;
  // ∂(θa, φa)/∂h_W.
  Eigen::Matrix<double, 2, 3> J_ang;
  J_ang << -hw.y() / rxy2, hw.x() / rxy2, 0,  //
      -hw.x() * hw.z() / (n2 * rxy), -hw.y() * hw.z() / (n2 * rxy), rxy / n2;
  // G_r: the anchor moves with (x, y) and rotates its lever arm with θ; the ray's azimuth turns with θ.
  const Eigen::Vector3d Rt = core::rot_z(r.theta) * T_B_C_.translation();
  init.G_r = MatX3::Zero(6, 3);
  init.G_r(0, 0) = 1;
  init.G_r(1, 1) = 1;
  init.G_r(0, 2) = -Rt.y();
  init.G_r(1, 2) = Rt.x();
  const Eigen::Vector3d dhw_dth(-hw.y(), hw.x(), 0.0);
  init.G_r.block(3, 2, 2, 1) = J_ang * dhw_dth;
  // G_z: through h_C = ((u − cu)/fu, (v − cv)/fv, 1).
  Eigen::Matrix<double, 3, 2> dhc_dz = Eigen::Matrix<double, 3, 2>::Zero();
  dhc_dz(0, 0) = 1.0 / camera_.fx;
  dhc_dz(1, 1) = 1.0 / camera_.fy;
  init.G_z = MatX6::Zero(6, 2);
  init.G_z.block(3, 0, 2, 2) = J_ang * R_WC * dhc_dz;
  init.P_extra = MatX6::Zero(6, 6);
  init.P_extra(5, 5) = opt_.sigma_rho * opt_.sigma_rho;
  return init;
}

double InverseDepthModel::linearity_index(const core::Pose2& r, const VecX6& y, double sigma_rho) const {
  const double rho = y(5);
  if (!(rho > 0) || !y.allFinite()) return std::numeric_limits<double>::infinity();
  const Eigen::Vector3d m = direction(y(3), y(4));
  const Eigen::Vector3d P = y.head<3>() + m / rho;
  const Eigen::Vector3d h = P - T_W_C(r).translation();
  const double d1 = h.norm();
  if (!(d1 > 1e-9)) return std::numeric_limits<double>::infinity();
  const double cos_alpha = m.dot(h) / d1;
  const double sigma_d = sigma_rho / (rho * rho);
  return 4.0 * sigma_d * std::fabs(cos_alpha) / d1;
}

std::shared_ptr<const MeasurementModel> InverseDepthModel::point_model() const {
  return std::make_shared<MonoPointModel>(camera_, T_B_C_, opt_.min_depth);
}

MonoPointModel::MonoPointModel(core::PinholeCamera camera, core::Isometry3 T_B_C, double min_depth)
    : camera_(std::move(camera)), T_B_C_(T_B_C), min_depth_(min_depth) {
  check_camera(camera_);
  if (!T_B_C_.matrix().allFinite()) throw std::invalid_argument("MonoPointModel: non-finite T_B_C");
}

std::optional<VecX6> MonoPointModel::predict(const core::Pose2& r, const VecX6& p, MatX3* J_z_r, MatX6* J_z_m) const {
  if (p.size() != 3 || !p.allFinite() || !r.is_finite()) return std::nullopt;
  const CameraRotation cr(T_B_C_, r.theta);
  const Eigen::Matrix3d R_CW = cr.R_CW();
  const Eigen::Vector3d t_WC = (core::to_isometry(r) * T_B_C_).translation();
  const Eigen::Vector3d h = R_CW * (p.head<3>() - t_WC);
  if (!(h.z() > std::max(min_depth_, 1e-9))) return std::nullopt;
  const Eigen::Matrix<double, 2, 3> Jp = projection_jacobian(camera_, h);
  if (J_z_m) *J_z_m = Jp * R_CW;
  if (J_z_r) {
    // h = R_CB (R_z(θ)ᵀ (p − (x, y, 0)) − t_BC).
    const Eigen::Vector3d w = p.head<3>() - Eigen::Vector3d(r.x, r.y, 0.0);
    Eigen::Matrix3d Jh;
    Jh.col(0) = -R_CW.col(0);
    Jh.col(1) = -R_CW.col(1);
    Jh.col(2) = cr.R_CB * d_rotT_dtheta(cr.R_BW * w);
    *J_z_r = Jp * Jh;
  }
  return project(camera_, h);
}

std::size_t convert_linear_landmarks(CovarianceSlamFilter& filter, const InverseDepthModel& model) {
  std::vector<std::uint64_t> ids;
  const core::Pose2 r = filter.pose();
  for (const auto& s : filter.state().slots()) {
    if (s.kind != LandmarkKind::kInverseDepth) continue;
    const int idx = filter.state().find(s.id);
    const VecX6 y = filter.state().landmark_mean(idx);
    const double var_rho = filter.state().P()(s.offset + 5, s.offset + 5);
    if (!(var_rho >= 0)) continue;
    if (model.linearity_index(r, y, std::sqrt(var_rho)) < model.options().linearity_threshold) ids.push_back(s.id);
  }
  std::size_t n = 0;
  for (auto id : ids) {
    const int idx = filter.state().find(id);
    if (idx < 0) continue;
    const VecX6 y = filter.state().landmark_mean(idx);
    Eigen::Matrix<double, 3, 6> J;
    const Eigen::Vector3d p = InverseDepthModel::to_point(y, &J);
    if (filter.reparameterize_landmark(id, LandmarkKind::kPoint3, VecX6(p), MatX6(J))) ++n;
  }
  return n;
}

std::optional<Eigen::Vector3d> landmark_xyz(const LandmarkEstimate& e, Eigen::Matrix3d* covariance) {
  if (e.kind == LandmarkKind::kPoint3 && e.mean.size() == 3) {
    if (covariance) *covariance = e.covariance.rows() == 3 ? Eigen::Matrix3d(e.covariance) : Eigen::Matrix3d::Zero();
    return Eigen::Vector3d(e.mean);
  }
  if (e.kind == LandmarkKind::kInverseDepth && e.mean.size() == 6) {
    if (!(e.mean(5) > 1e-6)) return std::nullopt;
    Eigen::Matrix<double, 3, 6> J;
    const Eigen::Vector3d p = InverseDepthModel::to_point(e.mean, &J);
    if (covariance) *covariance = e.covariance.rows() == 6 ? Eigen::Matrix3d(J * e.covariance * J.transpose()) : Eigen::Matrix3d::Zero();
    return p;
  }
  return std::nullopt;
}

}  // namespace dvslam::estimation
