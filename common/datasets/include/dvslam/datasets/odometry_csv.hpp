#pragma once
/// Plain CSV streams written beside a rendered sequence by `dvslam-world render` (and readable for
/// any recorded robot):
///   odometry.csv     `t_ns,v,w`                wheel odometry: forward speed (m/s), yaw rate (rad/s)
///   groundtruth.csv  `t_ns,x,y,theta,v,w`      planar ground truth of the robot frame B in W
/// Lines starting with '#' are comments (the first one names the columns); time stamps are integer
/// nanoseconds and must increase.
#include <string>
#include <vector>

#include "dvslam/core/error.hpp"
#include "dvslam/core/pose2.hpp"
#include "dvslam/core/time.hpp"

namespace dvslam::datasets {

struct OdometryRecord {
  core::TimeNs t_ns{0};
  double v{0};  ///< m/s
  double w{0};  ///< rad/s
};

struct Pose2Record {
  core::TimeNs t_ns{0};
  core::Pose2 pose;  ///< B in W (m, rad)
  double v{0};       ///< m/s
  double w{0};       ///< rad/s
};

/// Errors: "io", "parse" (file:line), "order", "empty".
core::Result<std::vector<OdometryRecord>> read_odometry_csv(const std::string& path);
core::Status write_odometry_csv(const std::string& path, const std::vector<OdometryRecord>& records);
core::Result<std::vector<Pose2Record>> read_pose2_csv(const std::string& path);
core::Status write_pose2_csv(const std::string& path, const std::vector<Pose2Record>& records);

}  // namespace dvslam::datasets
