#pragma once
/// A visual odometry stream: the visual motion (visual_motion.hpp) between consecutive feature frames,
/// from every tracked point, integrated into a dead-reckoned planar pose with a growing covariance —
/// the nav_msgs/Odometry the front-end publishes on rt/dvslam/visual_odom for other consumers
/// (navigation, recording, a robot without wheel encoders).
///
/// Not for a dvslam estimator: its pipeline computes its own visual motion from the tracks it does not
/// update with (SlamPipelineOptions::odometry = visual), because this stream uses every track and fed
/// as wheel odometry would count each landmark measurement twice.
#include <optional>
#include <unordered_map>

#include "dvslam/core/messages.hpp"
#include "dvslam/estimation/visual_motion.hpp"

namespace dvslam::estimation {

/// The rectified left camera, baseline and T_B_C a feature frame carries.
core::StereoRig rig_of(const core::FeatureFrame& f);

class VisualOdometry {
 public:
  explicit VisualOdometry(VisualMotionOptions options = {}, std::string frame_id = "odom",
                          std::string child_frame_id = "base_link");

  /// The message at this frame's stamp: nullopt for the first frame and for a frame not newer than the
  /// last. When the motion fails (counted by failures()) the pose continues at constant velocity with
  /// a covariance of 0.5 m/s and 0.2 rad/s over the interval.
  std::optional<core::Odometry> add(const core::FeatureFrame& frame);

  const core::Pose2& pose() const { return pose_; }
  std::uint64_t failures() const { return failures_; }
  /// The last frame's motion (nullopt after a failure).
  const std::optional<VisualMotion>& last_motion() const { return last_; }

 private:
  VisualMotionOptions opt_;
  std::string frame_id_, child_frame_id_;
  std::unordered_map<std::uint64_t, MotionPoint> prev_;
  std::optional<core::TimeNs> prev_stamp_;
  core::Isometry3 velocity_{core::Isometry3::Identity()};  ///< last T_prev_curr (constant-velocity guess)
  double velocity_dt_{0};
  core::Pose2 pose_;
  Eigen::Matrix3d P_{Eigen::Matrix3d::Zero()};
  std::optional<VisualMotion> last_;
  std::uint64_t failures_{0};
};

}  // namespace dvslam::estimation
