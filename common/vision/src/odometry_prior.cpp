#include "dvslam/vision/odometry_prior.hpp"

#include <algorithm>

namespace dvslam::vision {

bool OdometryPrior::add(core::TimeNs t_ns, const core::Pose2& pose) {
  if (!pose.is_finite()) return false;
  if (!samples_.empty() && t_ns <= samples_.back().t_ns) return false;
  samples_.push_back({t_ns, pose});
  while (samples_.size() > capacity_) samples_.pop_front();
  return true;
}

std::optional<core::Pose2> OdometryPrior::pose_at(core::TimeNs t) const {
  if (samples_.empty() || t < samples_.front().t_ns || t > samples_.back().t_ns) return std::nullopt;
  auto it = std::lower_bound(samples_.begin(), samples_.end(), t,
                             [](const Sample& s, core::TimeNs x) { return s.t_ns < x; });
  if (it->t_ns == t) return it->pose;
  const Sample& b = *it;
  const Sample& a = *(it - 1);
  const double f = static_cast<double>(t - a.t_ns) / static_cast<double>(b.t_ns - a.t_ns);
  const double dth = core::wrap_angle(b.pose.theta - a.pose.theta);
  return core::Pose2(a.pose.x + f * (b.pose.x - a.pose.x), a.pose.y + f * (b.pose.y - a.pose.y), a.pose.theta + f * dth);
}

std::optional<core::Isometry3> OdometryPrior::relative(core::TimeNs t_prev, core::TimeNs t_curr) const {
  const auto a = pose_at(t_prev), b = pose_at(t_curr);
  if (!a || !b) return std::nullopt;
  return core::to_isometry(core::Pose2::between(*a, *b));
}

}  // namespace dvslam::vision
