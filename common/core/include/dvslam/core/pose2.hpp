#pragma once
/// Planar robot pose r = (x, y, θ) in the world frame W (ALGORITHMS.md §1): SE(2) helpers.
#include <Eigen/Core>
#include <cmath>
#include <numbers>

namespace dvslam::core {

/// Wrap an angle to (-π, π].
inline double wrap_angle(double a) {
  constexpr double kTwoPi = 2.0 * std::numbers::pi;
  if (!std::isfinite(a)) return a;
  a = std::fmod(a + std::numbers::pi, kTwoPi);
  if (a <= 0.0) a += kTwoPi;
  return a - std::numbers::pi;
}

/// A planar pose: position (m) and heading (rad, wrapped to (-π, π]).
struct Pose2 {
  double x{0.0};      ///< m, world frame
  double y{0.0};      ///< m, world frame
  double theta{0.0};  ///< rad, heading about +z

  Pose2() = default;
  Pose2(double x_, double y_, double theta_) : x(x_), y(y_), theta(wrap_angle(theta_)) {}

  Eigen::Vector3d vector() const { return {x, y, theta}; }
  static Pose2 from_vector(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }
  Eigen::Vector2d translation() const { return {x, y}; }
  Eigen::Matrix2d rotation() const {
    const double c = std::cos(theta), s = std::sin(theta);
    return (Eigen::Matrix2d() << c, -s, s, c).finished();
  }

  /// this ⊕ other: other expressed in this frame, composed into the world.
  Pose2 operator*(const Pose2& o) const {
    const double c = std::cos(theta), s = std::sin(theta);
    return {x + c * o.x - s * o.y, y + s * o.x + c * o.y, theta + o.theta};
  }
  Pose2 inverse() const {
    const double c = std::cos(theta), s = std::sin(theta);
    return {-c * x - s * y, s * x - c * y, -theta};
  }
  /// The pose of `to` in the frame of `from`: from⁻¹ ⊕ to.
  static Pose2 between(const Pose2& from, const Pose2& to) { return from.inverse() * to; }

  /// Transform a point given in this frame into the parent frame.
  Eigen::Vector2d transform(const Eigen::Vector2d& p) const { return rotation() * p + translation(); }

  bool is_finite() const { return std::isfinite(x) && std::isfinite(y) && std::isfinite(theta); }
};

}  // namespace dvslam::core
