#pragma once
/// Wheel-odometry velocity samples (t, v, ω) → dead-reckoned nav_msgs/Odometry with a growing
/// covariance (unicycle model, ALGORITHMS.md §2). The odometry_bridge service publishes these; offline
/// runs build the same messages so that SlamPipeline sees identical input either way.
#include <optional>
#include <string>

#include "dvslam/core/messages.hpp"
#include "dvslam/estimation/motion_model.hpp"

namespace dvslam::estimation {

struct OdometryIntegratorOptions {
  double sigma_v{0.02};  ///< assumed noise of v (m/s), for the covariances
  double sigma_w{0.02};  ///< assumed noise of ω (rad/s)
  bool exact_arc{false};
  std::string frame_id{"odom"};
  std::string child_frame_id{"base_link"};
};

class OdometryIntegrator {
 public:
  explicit OdometryIntegrator(OdometryIntegratorOptions opt = {}, const core::Pose2& start = {});
  /// Integrate up to t_ns with the previous sample's velocity held over the interval, then return the
  /// message for time t_ns carrying (v, w) as its twist.
  core::Odometry add(core::TimeNs t_ns, double v, double w);
  const core::Pose2& pose() const { return pose_; }
  const Eigen::Matrix3d& covariance() const { return P_; }

 private:
  OdometryIntegratorOptions opt_;
  UnicycleModel model_;
  core::Pose2 pose_;
  Eigen::Matrix3d P_{Eigen::Matrix3d::Zero()};
  struct Last {
    core::TimeNs t_ns;
    double v, w;
  };
  std::optional<Last> last_;
};

}  // namespace dvslam::estimation
