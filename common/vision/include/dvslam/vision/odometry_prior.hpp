#pragma once
/// The front-end's motion prior from odometry (ALGORITHMS.md §2, §8): keeps the recent dead-reckoned
/// poses (nav_msgs/Odometry of odometry_bridge, W = odom frame) and gives the relative robot motion
/// between two image stamps, T_prev_curr = pose of B at t_curr in B at t_prev, by linear
/// interpolation of the pose (θ along the shorter arc) between the bracketing samples. The tracker's
/// predictions (tracking.hpp) take exactly this transform.
#include <cstddef>
#include <optional>

#include "dvslam/core/messages.hpp"
#include "dvslam/core/pose2.hpp"
#include "dvslam/core/pose_history.hpp"
#include "dvslam/core/se3.hpp"
#include "dvslam/core/time.hpp"

namespace dvslam::vision {

class OdometryPrior {
 public:
  /// Keeps at most `capacity` samples (oldest dropped): 10 s at 100 Hz by default.
  explicit OdometryPrior(std::size_t capacity = 1000) : history_(options(capacity)) {}

  /// Adds a sample; a stamp not newer than the last one is ignored (returns false).
  bool add(core::TimeNs t_ns, const core::Pose2& pose_odom) { return history_.add(t_ns, pose_odom); }
  bool add(const core::Odometry& odom) { return add(odom.header.stamp_ns, odom.pose2()); }

  /// Dead-reckoned pose at t: interpolated inside the buffer; empty outside it (no extrapolation).
  std::optional<core::Pose2> pose_at(core::TimeNs t_ns) const { return history_.at(t_ns); }
  /// T_prev_curr between two stamps (identity rotation/translation when equal); empty when either is
  /// outside the buffer.
  std::optional<core::Isometry3> relative(core::TimeNs t_prev_ns, core::TimeNs t_curr_ns) const {
    return history_.relative(t_prev_ns, t_curr_ns);
  }

  std::size_t size() const { return history_.size(); }
  /// Stamp of the newest sample (0 when empty).
  core::TimeNs newest() const { return history_.newest().value_or(0); }
  void clear() { history_.clear(); }

 private:
  /// The pose history's offline policy: nothing outside the samples, non-finite poses refused.
  static core::PoseHistoryOptions options(std::size_t capacity) {
    core::PoseHistoryOptions o;
    o.capacity = capacity < 2 ? 2 : capacity;
    o.reject_nonfinite = true;
    return o;
  }
  core::PoseHistory history_;
};

}  // namespace dvslam::vision
