#pragma once
/// Middleware-free counterparts of the wire types (idl/). Services and libraries use these; only
/// common/transport converts them to and from the generated DDS types (and validates them there).
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "dvslam/core/pose2.hpp"
#include "dvslam/core/se3.hpp"
#include "dvslam/core/time.hpp"

namespace dvslam::core {

using Matrix6d = Eigen::Matrix<double, 6, 6>;
/// A 64-D SURF descriptor (unit norm).
using Descriptor = std::array<float, 64>;

/// std_msgs/Header: stamp (ns) and frame.
struct Header {
  TimeNs stamp_ns{0};
  std::string frame_id;
  bool operator==(const Header&) const = default;
};

/// A 3D pose with a 6x6 covariance over (x, y, z, rot x, rot y, rot z) — geometry_msgs/PoseWithCovarianceStamped.
struct PoseWithCovarianceStamped {
  Header header;
  Eigen::Vector3d position{Eigen::Vector3d::Zero()};           ///< m
  Eigen::Quaterniond orientation{Eigen::Quaterniond::Identity()};
  Matrix6d covariance{Matrix6d::Zero()};

  /// The planar part (x, y, yaw) and its 3x3 covariance (rows/cols 0, 1, 5).
  Pose2 pose2() const { return to_pose2(make_isometry(position, orientation)); }
  Eigen::Matrix3d covariance2() const;
  static PoseWithCovarianceStamped from_pose2(const Header& h, const Pose2& r, const Eigen::Matrix3d& P_rr);
};

/// nav_msgs/Odometry: the dead-reckoned pose (W = odom frame) and the body twist, with covariances.
struct Odometry {
  Header header;                  ///< frame_id = "odom"
  std::string child_frame_id;     ///< "base_link"
  Eigen::Vector3d position{Eigen::Vector3d::Zero()};
  Eigen::Quaterniond orientation{Eigen::Quaterniond::Identity()};
  Matrix6d pose_covariance{Matrix6d::Zero()};
  Eigen::Vector3d linear{Eigen::Vector3d::Zero()};   ///< m/s in the body frame (v = linear.x)
  Eigen::Vector3d angular{Eigen::Vector3d::Zero()};  ///< rad/s (ω = angular.z)
  Matrix6d twist_covariance{Matrix6d::Zero()};

  Pose2 pose2() const { return to_pose2(make_isometry(position, orientation)); }
  double v() const { return linear.x(); }
  double w() const { return angular.z(); }
};

/// sensor_msgs/Image (8-bit grayscale "mono8" in this project; other encodings pass through).
struct Image {
  Header header;
  std::uint32_t width{0}, height{0};
  std::string encoding{"mono8"};
  std::uint8_t is_bigendian{0};
  std::uint32_t step{0};  ///< bytes per row
  std::vector<std::uint8_t> data;
};

/// sensor_msgs/RegionOfInterest.
struct RegionOfInterest {
  std::uint32_t x_offset{0}, y_offset{0}, height{0}, width{0};
  bool do_rectify{false};
  bool operator==(const RegionOfInterest&) const = default;
};

/// sensor_msgs/CameraInfo.
struct CameraInfo {
  Header header;
  std::uint32_t height{0}, width{0};
  std::string distortion_model{"plumb_bob"};
  std::vector<double> d;
  std::array<double, 9> k{};
  std::array<double, 9> r{};
  std::array<double, 12> p{};
  std::uint32_t binning_x{0}, binning_y{0};
  RegionOfInterest roi;
};

/// One image feature with its 3D point (stereo) or bearing (monocular) — dvslam_msgs/Feature.
struct Feature {
  float u{0}, v{0};          ///< rectified left pixel (px)
  float scale{0};            ///< SURF scale (px)
  float orientation{0};      ///< rad; 0 for U-SURF
  float response{0};         ///< Hessian response
  std::int8_t laplacian{1};  ///< ±1
  Descriptor descriptor{};
  bool has_point{false};
  Eigen::Vector3d point_B{Eigen::Vector3d::Zero()};  ///< m, robot frame
  Eigen::Matrix3d cov_B{Eigen::Matrix3d::Zero()};    ///< m², robot frame
  Eigen::Vector3d ray_B{Eigen::Vector3d::UnitX()};   ///< unit bearing, robot frame
  float disparity{0};        ///< px
  std::uint64_t track_id{0};
  std::uint32_t track_length{0};
  bool dynamic{false};
};

/// The features of one frame — dvslam_msgs/FeatureFrame.
struct FeatureFrame {
  Header header;  ///< stamp = capture time, frame_id = "base_link"
  std::string camera_id;
  std::uint64_t frame_index{0};
  std::uint32_t image_width{0}, image_height{0};
  double fx{0}, fy{0}, cx{0}, cy{0};  ///< rectified left intrinsics (px)
  double baseline{0};                 ///< m (0: monocular)
  Isometry3 T_B_C{Isometry3::Identity()};
  TimeNs capture_wall_ns{0};
  TimeNs processed_wall_ns{0};
  std::vector<Feature> features;
};

/// One map landmark — dvslam_msgs/Landmark.
struct Landmark {
  std::uint64_t id{0};
  Eigen::Vector3d position{Eigen::Vector3d::Zero()};  ///< m, world
  Eigen::Matrix3d covariance{Eigen::Matrix3d::Zero()};
  Descriptor descriptor{};
  std::uint32_t observations{0};
  bool active{false};
};

/// An estimator's map — dvslam_msgs/LandmarkArray.
struct LandmarkArray {
  Header header;
  std::string filter;
  std::vector<Landmark> landmarks;
};

/// A verified correspondence — dvslam_msgs/Correspondence.
struct Correspondence {
  std::uint32_t feature_index{0};
  std::uint64_t track_id{0};
  std::uint64_t landmark_id{0};
  Eigen::Vector3d query_point{Eigen::Vector3d::Zero()};  ///< m, query robot frame
  Eigen::Vector3d old_point{Eigen::Vector3d::Zero()};    ///< m, keyframe robot frame
};

/// A verified place recognition — dvslam_msgs/PlaceMatch.
struct PlaceMatch {
  Header header;
  std::uint64_t query_frame_index{0};
  std::uint64_t keyframe_index{0};
  TimeNs keyframe_stamp_ns{0};
  double score{0};
  std::uint32_t inliers{0};
  Isometry3 T_kf_query{Isometry3::Identity()};
  std::vector<Correspondence> correspondences;
};

/// Service health — dvslam_msgs/ServiceStatus.
struct ServiceStatus {
  enum class State : std::uint8_t { kStarting = 0, kRunning = 1, kDegraded = 2, kStopping = 3, kError = 4 };
  TimeNs stamp_ns{0};
  std::string service, host;
  std::int32_t pid{0};
  State state{State::kStarting};
  std::uint64_t received{0}, processed{0}, dropped{0}, rejected{0};
  double rate_in_hz{0}, rate_out_hz{0};
  double latency_ms_p50{0}, latency_ms_p99{0};
  double cpu_s{0}, rss_mb{0};
  std::string message;
  std::vector<std::pair<std::string, std::uint64_t>> counters;
};

/// Per-step estimator diagnostics — dvslam_msgs/EstimatorDiagnostics.
struct EstimatorDiagnostics {
  Header header;
  std::string filter;
  std::uint64_t frame_index{0};
  double nis{0};
  std::uint32_t updates{0}, rejected{0}, new_landmarks{0}, landmarks{0}, active_landmarks{0};
  double step_time_us{0};
  double pose_covariance_trace{0};
  std::vector<double> psi_diagonal;
  std::vector<double> posterior_errors;
  TimeNs capture_wall_ns{0};
  TimeNs features_wall_ns{0};  ///< the frame's processed_wall_ns: when the front-end published it
  /// Tracking status (issue 20): "initializing" (no pose yet), "tracking", "lost" (the frames no longer
  /// fit: a kidnap, or nothing of the map in view), "relocalized" (this frame found the pose in the map).
  std::string tracking_state{"tracking"};
  std::string tracking_reason;
};

}  // namespace dvslam::core
