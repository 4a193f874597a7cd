#include "dvslam/core/pose_history.hpp"

#include <algorithm>
#include <cstdlib>

namespace dvslam::core {

bool PoseHistory::add(TimeNs t, const Pose2& pose) {
  if (opt_.reject_nonfinite && !pose.is_finite()) return false;
  if (!samples_.empty() && t <= samples_.back().first) return false;
  samples_.emplace_back(t, pose);
  while (samples_.size() > opt_.capacity) samples_.pop_front();
  while (!samples_.empty() && to_seconds(t - samples_.front().first) > opt_.keep_s) samples_.pop_front();
  return true;
}

std::optional<Pose2> PoseHistory::at(TimeNs t) const {
  if (samples_.empty()) return std::nullopt;
  const auto& [t_first, p_first] = samples_.front();
  const auto& [t_last, p_last] = samples_.back();
  if (t < t_first) {
    if (opt_.nearest_ns > 0 && t_first - t <= opt_.nearest_ns) return p_first;
    return std::nullopt;
  }
  if (t > t_last) {
    if (opt_.hold_ahead_s > 0 && to_seconds(t - t_last) <= opt_.hold_ahead_s) return p_last;
    if (opt_.nearest_ns > 0 && t - t_last <= opt_.nearest_ns) return p_last;
    return std::nullopt;
  }
  auto it = std::lower_bound(samples_.begin(), samples_.end(), t, [](const auto& s, TimeNs x) { return s.first < x; });
  if (it->first == t) return it->second;  // exact stamp (also the very first sample)
  const auto& [ta, a] = *(it - 1);
  const auto& [tb, b] = *it;
  const double f = static_cast<double>(t - ta) / static_cast<double>(tb - ta);
  const double theta = a.theta + f * wrap_angle(b.theta - a.theta);
  return Pose2(a.x + f * (b.x - a.x), a.y + f * (b.y - a.y), opt_.wrap_heading ? wrap_angle(theta) : theta);
}

std::optional<Isometry3> PoseHistory::relative(TimeNs t_prev, TimeNs t_curr) const {
  const auto a = at(t_prev), b = at(t_curr);
  if (!a || !b) return std::nullopt;
  return to_isometry(Pose2::between(*a, *b));
}

}  // namespace dvslam::core
