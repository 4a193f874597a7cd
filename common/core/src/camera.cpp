#include "dvslam/core/camera.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace dvslam::core {

Eigen::Vector2d PinholeCamera::distort(const Eigen::Vector2d& xn) const {
  if (distortion.is_zero()) return xn;
  const auto& d = distortion;
  const double x = xn.x(), y = xn.y();
  const double r2 = x * x + y * y;
  const double radial = 1.0 + r2 * (d.k1 + r2 * (d.k2 + r2 * d.k3));
  const double dx = 2.0 * d.p1 * x * y + d.p2 * (r2 + 2.0 * x * x);
  const double dy = d.p1 * (r2 + 2.0 * y * y) + 2.0 * d.p2 * x * y;
  return {x * radial + dx, y * radial + dy};
}

Eigen::Vector2d PinholeCamera::undistort(const Eigen::Vector2d& xd) const {
  if (distortion.is_zero()) return xd;
  // Fixed-point iteration x ← (x_d − tangential(x)) / radial(x), as OpenCV's undistortPoints.
  Eigen::Vector2d x = xd;
  const auto& d = distortion;
  for (int it = 0; it < 20; ++it) {
    const double r2 = x.squaredNorm();
    const double radial = 1.0 + r2 * (d.k1 + r2 * (d.k2 + r2 * d.k3));
    const double dx = 2.0 * d.p1 * x.x() * x.y() + d.p2 * (r2 + 2.0 * x.x() * x.x());
    const double dy = d.p1 * (r2 + 2.0 * x.y() * x.y()) + 2.0 * d.p2 * x.x() * x.y();
    const Eigen::Vector2d next((xd.x() - dx) / radial, (xd.y() - dy) / radial);
    if ((next - x).norm() < 1e-12) return next;
    x = next;
  }
  return x;
}

std::optional<Eigen::Vector2d> PinholeCamera::project(const Eigen::Vector3d& p_C) const {
  if (!(p_C.z() > 1e-9)) return std::nullopt;
  const Eigen::Vector2d xd = distort(p_C.head<2>() / p_C.z());
  return Eigen::Vector2d(fx * xd.x() + cx, fy * xd.y() + cy);
}

Eigen::Vector3d PinholeCamera::unproject(const Eigen::Vector2d& uv) const {
  const Eigen::Vector2d xd((uv.x() - cx) / fx, (uv.y() - cy) / fy);
  const Eigen::Vector2d xn = undistort(xd);
  return Eigen::Vector3d(xn.x(), xn.y(), 1.0).normalized();
}

void PinholeCamera::validate() const {
  auto bad = [](const std::string& what) { throw std::invalid_argument("camera: " + what); };
  if (width <= 0 || height <= 0) bad("image size must be positive (got " + std::to_string(width) + "x" + std::to_string(height) + ")");
  if (!(fx > 0) || !(fy > 0) || !std::isfinite(fx) || !std::isfinite(fy)) bad("focal lengths must be positive and finite");
  if (!std::isfinite(cx) || !std::isfinite(cy)) bad("principal point must be finite");
  const auto& d = distortion;
  if (!std::isfinite(d.k1 + d.k2 + d.p1 + d.p2 + d.k3)) bad("distortion coefficients must be finite");
}

std::optional<Eigen::Vector3d> StereoRig::project_stereo(const Eigen::Vector3d& p_C) const {
  if (!(p_C.z() > 1e-9)) return std::nullopt;
  const double u = left.fx * p_C.x() / p_C.z() + left.cx;
  const double v = left.fy * p_C.y() / p_C.z() + left.cy;
  const double d = left.fx * baseline / p_C.z();
  return Eigen::Vector3d(u, v, u - d);
}

std::optional<Eigen::Vector3d> StereoRig::triangulate(double u, double v, double d) const {
  if (!(d > 0.0) || !std::isfinite(u) || !std::isfinite(v)) return std::nullopt;
  const double Z = left.fx * baseline / d;
  // Z = f b / d, X = (u − c_u) Z / f_x, Y = (v − c_v) Z / f_y (§3.2; equal to (v − c_v) b / d when fx = fy).
  return Eigen::Vector3d((u - left.cx) * Z / left.fx, (v - left.cy) * Z / left.fy, Z);
}

void StereoRig::validate() const {
  left.validate();
  if (!(baseline > 0) || !std::isfinite(baseline)) throw std::invalid_argument("stereo rig: baseline must be positive");
  if (!T_B_C.matrix().allFinite()) throw std::invalid_argument("stereo rig: T_B_C must be finite");
}

}  // namespace dvslam::core
