#pragma once
/// Calibration on the wire: sensor_msgs/CameraInfo pairs in the ROS stereo convention, so the robot
/// (camera_capture) publishes its calibration and a front-end anywhere rectifies from it.
///   K, D: the raw camera (plumb_bob); R: rotation raw → rectified; P: rectified projection,
///   P_right(0,3) = −fx·baseline.
#include <utility>

#include "dvslam/core/error.hpp"
#include "dvslam/core/messages.hpp"
#include "dvslam/vision/calibration.hpp"

namespace dvslam::service {

/// camera_info of the left and right camera of a calibration (rectification by vision::StereoRectifier).
std::pair<core::CameraInfo, core::CameraInfo> camera_infos(const vision::StereoCalibration& calib);

/// The inverse: T_R_L from R_left, R_right and the baselines of P; T_B_L is not in camera_info, the
/// caller gives the robot-frame pose of the left camera. Errors: "bad_calibration".
core::Result<vision::StereoCalibration> calibration_from_camera_infos(const core::CameraInfo& left,
                                                                      const core::CameraInfo& right,
                                                                      const core::Isometry3& T_B_L);

}  // namespace dvslam::service
