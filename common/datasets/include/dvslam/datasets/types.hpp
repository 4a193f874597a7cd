#pragma once
/// Types shared by the dataset readers.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <optional>
#include <vector>

#include "dvslam/core/se3.hpp"
#include "dvslam/core/time.hpp"

namespace dvslam::datasets {

/// A time-stamped 3D pose: T_W_S, the pose of a sensor/body frame S in the data set's world frame W.
struct StampedPose {
  core::TimeNs t_ns{0};
  core::Isometry3 T{core::Isometry3::Identity()};
};

/// Pose at time t by interpolation between the two neighbouring samples (linear in translation,
/// slerp in rotation); empty outside the samples' span or when the neighbours are more than `max_gap_ns`
/// apart. `poses` must be sorted by time.
std::optional<core::Isometry3> interpolate_pose(const std::vector<StampedPose>& poses, core::TimeNs t_ns,
                                                core::TimeNs max_gap_ns = 100'000'000);

}  // namespace dvslam::datasets
