#include "scale_world.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

namespace dvslam::tools {

namespace {
constexpr double kPi = std::numbers::pi;
}

ScaleWorld::ScaleWorld(const ScaleWorldOptions& o) : opt_(o), rng_(o.seed) {
  if (o.landmarks < 1 || !(o.density > 0) || !(o.obs_per_step > 0) || !(o.fov_deg > 0 && o.fov_deg <= 360) ||
      !(o.speed > 0) || !(o.dt > 0))
    throw std::invalid_argument("ScaleWorld: invalid options");
  side_ = std::sqrt(o.landmarks / o.density);
  half_fov_ = 0.5 * o.fov_deg * kPi / 180.0;
  // Sector area ½ θ r² holds density · ½ θ r² landmarks on average.
  range_ = std::sqrt(2.0 * o.obs_per_step / (o.density * 2.0 * half_fov_));
  std::uniform_real_distribution<double> U(0.0, 1.0);
  landmarks_.reserve(static_cast<std::size_t>(o.landmarks));
  for (int i = 0; i < o.landmarks; ++i) {
    const Eigen::Vector3d m(side_ * U(rng_), side_ * U(rng_), o.stereo ? 0.2 + 1.8 * U(rng_) : 0.0);
    landmarks_.push_back(m);
    grid_[cell_key(static_cast<long>(std::floor(m.x() / range_)), static_cast<long>(std::floor(m.y() / range_)))]
        .push_back(static_cast<std::uint32_t>(i));
  }
  // Lawnmower lanes along x, one sensor range apart.
  const double margin = std::min(2.0, 0.25 * side_);
  const double lane = std::max(1.0, range_);
  bool left_to_right = true;
  for (double y = std::min(0.5 * lane, 0.5 * side_); y <= side_ - std::min(0.5 * lane, 0.5 * side_) + 1e-9; y += lane) {
    const double xa = left_to_right ? margin : side_ - margin, xb = left_to_right ? side_ - margin : margin;
    waypoints_.emplace_back(xa, y);
    waypoints_.emplace_back(xb, y);
    left_to_right = !left_to_right;
  }
  if (waypoints_.size() < 2) waypoints_ = {{margin, 0.5 * side_}, {side_ - margin, 0.5 * side_}};
  start_ = core::Pose2(waypoints_[0].x(), waypoints_[0].y(),
                       std::atan2(waypoints_[1].y() - waypoints_[0].y(), waypoints_[1].x() - waypoints_[0].x()));
  truth_ = start_;
  // Count the steps of one pass by running the route controller alone.
  const auto rng_state = rng_;
  std::size_t steps = 0;
  while (direction_ == 1 && steps < 100000000) {
    step_route_only();
    ++steps;
  }
  mapping_steps_ = steps;
  truth_ = start_;
  next_wp_ = 1;
  direction_ = 1;
  rng_ = rng_state;
}

estimation::Control ScaleWorld::step_route_only() {
  // Turn towards the next waypoint; slow down in sharp turns.
  const Eigen::Vector2d wp = waypoints_[next_wp_];
  const double dx = wp.x() - truth_.x, dy = wp.y() - truth_.y;
  const double err = core::wrap_angle(std::atan2(dy, dx) - truth_.theta);
  estimation::Control u;
  u.dt = opt_.dt;
  u.w = std::clamp(3.0 * err, -opt_.max_turn_rate, opt_.max_turn_rate);
  u.v = opt_.speed * std::max(0.2, std::cos(err));
  const double c = std::cos(truth_.theta), s = std::sin(truth_.theta);
  truth_ = core::Pose2(truth_.x + u.dt * u.v * c, truth_.y + u.dt * u.v * s, truth_.theta + u.dt * u.w);
  if (std::hypot(wp.x() - truth_.x, wp.y() - truth_.y) < std::max(0.5, 1.5 * opt_.speed * opt_.dt)) {
    // Next waypoint; the route runs back and forth along the lanes.
    if (direction_ > 0 && next_wp_ + 1 >= waypoints_.size())
      direction_ = -1;
    else if (direction_ < 0 && next_wp_ == 0)
      direction_ = 1;
    next_wp_ = static_cast<std::size_t>(static_cast<long>(next_wp_) + direction_);
  }
  return u;
}

ScaleStep ScaleWorld::step() {
  ScaleStep st;
  const estimation::Control true_u = step_route_only();
  st.truth = truth_;
  st.u = true_u;
  st.u.v += opt_.sigma_v * n01_(rng_);
  st.u.w += opt_.sigma_w * n01_(rng_);
  st.u.M = Eigen::Vector2d(opt_.sigma_v * opt_.sigma_v, opt_.sigma_w * opt_.sigma_w).asDiagonal();
  observe(truth_, st.obs);
  return st;
}

void ScaleWorld::observe(const core::Pose2& r, std::vector<estimation::Observation>& out) {
  out.clear();
  const long x0 = static_cast<long>(std::floor((r.x - range_) / range_)),
             x1 = static_cast<long>(std::floor((r.x + range_) / range_));
  const long y0 = static_cast<long>(std::floor((r.y - range_) / range_)),
             y1 = static_cast<long>(std::floor((r.y + range_) / range_));
  const double c = std::cos(r.theta), s = std::sin(r.theta);
  for (long ix = x0; ix <= x1; ++ix) {
    for (long iy = y0; iy <= y1; ++iy) {
      const auto it = grid_.find(cell_key(ix, iy));
      if (it == grid_.end()) continue;
      for (std::uint32_t i : it->second) {
        const Eigen::Vector3d& m = landmarks_[i];
        const double dx = m.x() - r.x, dy = m.y() - r.y;
        const double d = std::hypot(dx, dy);
        if (d > range_ || d < 0.3) continue;
        const double bx = c * dx + s * dy, by = -s * dx + c * dy;
        if (std::abs(std::atan2(by, bx)) > half_fov_) continue;
        estimation::Observation o;
        o.landmark_id = i + 1;
        if (opt_.stereo) {
          const double sz = opt_.sigma_z * std::max(1.0, d);
          o.z = Eigen::Vector3d(bx + sz * n01_(rng_), by + sz * n01_(rng_), m.z() + sz * n01_(rng_));
          o.R = Eigen::Vector3d::Constant(sz * sz).asDiagonal();
        } else {
          o.z = Eigen::Vector2d(d + opt_.sigma_range * n01_(rng_),
                                core::wrap_angle(std::atan2(by, bx) + opt_.sigma_bearing * n01_(rng_)));
          o.R = Eigen::Vector2d(opt_.sigma_range * opt_.sigma_range, opt_.sigma_bearing * opt_.sigma_bearing)
                    .asDiagonal();
        }
        out.push_back(std::move(o));
      }
    }
  }
}

}  // namespace dvslam::tools
