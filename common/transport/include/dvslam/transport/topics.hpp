#pragma once
/// Topic names, in one place (DESIGN.md "Services and topics"). ROS 2 wire convention: "rt/" + the ROS
/// name, so a ROS 2 machine on the same domain sees e.g. /dvslam/odom.
#include <cctype>
#include <string>

namespace dvslam::transport::topics {

inline constexpr const char* kLeftImage = "rt/dvslam/camera/left/image_raw";
inline constexpr const char* kRightImage = "rt/dvslam/camera/right/image_raw";
inline constexpr const char* kLeftCameraInfo = "rt/dvslam/camera/left/camera_info";
inline constexpr const char* kRightCameraInfo = "rt/dvslam/camera/right/camera_info";
/// The left camera's pose in the robot frame (geometry_msgs/PoseWithCovarianceStamped, frame_id
/// "base_link", latched like camera_info): what ROS keeps on /tf_static, here one topic of our own.
inline constexpr const char* kCameraExtrinsics = "rt/dvslam/camera/extrinsics";
inline constexpr const char* kOdometry = "rt/dvslam/odom";
/// The front-end's frame-to-frame visual odometry (nav_msgs/Odometry, dead-reckoned like rt/dvslam/odom).
inline constexpr const char* kVisualOdometry = "rt/dvslam/visual_odom";
inline constexpr const char* kFeatures = "rt/dvslam/features";
inline constexpr const char* kPlaceMatch = "rt/dvslam/place/match";
inline constexpr const char* kGroundTruth = "rt/dvslam/ground_truth/pose";
inline constexpr const char* kStatus = "rt/dvslam/status";

/// A topic name a config may set instead of a default (e.g. `features_topic`, to run a second front-end
/// and estimator on their own stream): "rt/" then '/'-separated parts of letters, digits and '_'.
/// Returns an empty string when valid, else what is wrong.
inline std::string check_name(const std::string& name) {
  if (name.rfind("rt/", 0) != 0) return "must start with rt/ (the ROS 2 wire prefix)";
  if (name.size() == 3 || name.back() == '/') return "has an empty last part";
  char prev = '/';
  for (std::size_t i = 3; i < name.size(); ++i) {
    const char ch = name[i];
    if (ch == '/' && prev == '/') return "has an empty part";
    if (ch != '/' && !(std::isalnum(static_cast<unsigned char>(ch)) || ch == '_'))
      return "use letters, digits, '_' and '/'";
    prev = ch;
  }
  return {};
}

/// Per estimator instance (several run side by side): rt/dvslam/<instance>/{pose,map,diagnostics}.
inline std::string estimator_pose(const std::string& instance) { return "rt/dvslam/" + instance + "/pose"; }
inline std::string estimator_map(const std::string& instance) { return "rt/dvslam/" + instance + "/map"; }
inline std::string estimator_diagnostics(const std::string& instance) {
  return "rt/dvslam/" + instance + "/diagnostics";
}

/// QoS profile names in deploy/qos.xml: "<stream>_writer" / "<stream>_reader".
namespace qos {
inline constexpr const char* kImage = "image";             ///< RELIABLE, KEEP_LAST 4 (50 ms heartbeat)
inline constexpr const char* kCameraInfo = "camera_info";  ///< RELIABLE, TRANSIENT_LOCAL, KEEP_LAST 1
inline constexpr const char* kOdometry = "odometry";       ///< RELIABLE, TRANSIENT_LOCAL, KEEP_LAST 1000
inline constexpr const char* kFeatures = "features";       ///< RELIABLE, writer TRANSIENT_LOCAL, KEEP_LAST 150
/// The estimators' features reader: TRANSIENT_LOCAL, so the writer's history replays what a resumed or
/// late estimator missed.
inline constexpr const char* kFeaturesReplay = "features_replay";  ///< reader profile only
inline constexpr const char* kPose = "pose";                         ///< RELIABLE, TRANSIENT_LOCAL, KEEP_LAST 100
inline constexpr const char* kMap = "map";                           ///< RELIABLE, TRANSIENT_LOCAL, KEEP_LAST 1
inline constexpr const char* kDiagnostics = "diagnostics";           ///< RELIABLE, KEEP_LAST 50
inline constexpr const char* kPlaceMatch = "place_match";            ///< RELIABLE, KEEP_LAST 20
inline constexpr const char* kGroundTruth = "ground_truth";          ///< RELIABLE, TRANSIENT_LOCAL, KEEP_LAST 500
inline constexpr const char* kStatus = "status";                     ///< RELIABLE, KEEP_LAST 1, liveliness lease
}  // namespace qos

}  // namespace dvslam::transport::topics
