#pragma once
/// The front-end's motion prior from odometry (ALGORITHMS.md §2, §8): keeps the recent dead-reckoned
/// poses (nav_msgs/Odometry of odometry_bridge, W = odom frame) and gives the relative robot motion
/// between two image stamps, T_prev_curr = pose of B at t_curr in B at t_prev, by linear
/// interpolation of the pose (θ along the shorter arc) between the bracketing samples. The tracker's
/// predictions (tracking.hpp) take exactly this transform.
#include <cstddef>
#include <deque>
#include <optional>

#include "dvslam/core/messages.hpp"
#include "dvslam/core/pose2.hpp"
#include "dvslam/core/se3.hpp"
#include "dvslam/core/time.hpp"

namespace dvslam::vision {

class OdometryPrior {
 public:
  /// Keeps at most `capacity` samples (oldest dropped): 10 s at 100 Hz by default.
  explicit OdometryPrior(std::size_t capacity = 1000) : capacity_(capacity < 2 ? 2 : capacity) {}

  /// Adds a sample; a stamp not newer than the last one is ignored (returns false).
  bool add(core::TimeNs t_ns, const core::Pose2& pose_odom);
  bool add(const core::Odometry& odom) { return add(odom.header.stamp_ns, odom.pose2()); }

  /// Dead-reckoned pose at t: interpolated inside the buffer; empty outside it (no extrapolation).
  std::optional<core::Pose2> pose_at(core::TimeNs t_ns) const;
  /// T_prev_curr between two stamps (identity rotation/translation when equal); empty when either is
  /// outside the buffer.
  std::optional<core::Isometry3> relative(core::TimeNs t_prev_ns, core::TimeNs t_curr_ns) const;

  std::size_t size() const { return samples_.size(); }
  /// Stamp of the newest sample (0 when empty).
  core::TimeNs newest() const { return samples_.empty() ? 0 : samples_.back().t_ns; }
  void clear() { samples_.clear(); }

 private:
  struct Sample {
    core::TimeNs t_ns;
    core::Pose2 pose;
  };
  std::size_t capacity_;
  std::deque<Sample> samples_;
};

}  // namespace dvslam::vision
