#pragma once
/// feature_frontend: stereo image pairs (+ odometry for the motion prediction) → SURF features, stereo
/// 3D points with covariance, tracks and moving-object labels → dvslam_msgs/FeatureFrame on
/// rt/dvslam/features. Runs on the robot (ship features, not images, over a thin link) or on the
/// backend. The calibration comes from the camera_info topics (ROS stereo convention) or a file; the
/// left camera's pose on the robot (T_B_L) from the camera (rt/dvslam/camera/extrinsics) or the
/// config. The logic (pairing, prediction, the frame step) is runtime/frontend_session.hpp's.
#include <memory>
#include <optional>
#include <string>

#include "dvslam/core/config.hpp"
#include "dvslam/core/pose2.hpp"
#include "dvslam/estimation/visual_motion.hpp"
#include "dvslam/runtime/frontend_session.hpp"
#include "dvslam/service/service.hpp"
#include "dvslam/transport/topics.hpp"
#include "dvslam/vision/frontend.hpp"

namespace dvslam::feature_frontend {

struct Options {
  /// camera_info (from the topics) | a calibration file (datasets::load_stereo_calibration).
  std::string calibration{"camera_info"};
  /// Left camera in the robot frame, 12 numbers row-major 3×4 (camera_info mode, T_B_L_from: config).
  std::vector<double> T_B_L;
  /// Where T_B_L comes from in camera_info mode: "camera" (the camera's latched
  /// rt/dvslam/camera/extrinsics: a rendered world's rig, KITTI's mounting estimated by camera_capture)
  /// or "config" (T_B_L).
  enum class MountingSource { kCamera, kConfig };
  MountingSource T_B_L_from{MountingSource::kCamera};
  /// The tracking prediction: "auto" (the odometry where it covers the pair, else the front-end's own
  /// constant-velocity prior of its last ego-motion: a camera without wheel odometry, or a dropout),
  /// "odometry" (odometry only; identity when it does not cover) or "visual" (always its own prior,
  /// never waits for odometry).
  runtime::MotionPrior motion_prior{runtime::MotionPrior::kAuto};
  /// Monocular (§4.2): the left images only (the right ones are not read), features with their
  /// rectified pixel and no stereo point (frames with baseline 0), for estimators with
  /// `pipeline.observation: mono_pixel`. The tracking prediction is the odometry's (identity where it
  /// does not cover: there is no visual motion without depth). With calibration: camera_info only the
  /// left camera_info is needed. No visual odometry is published.
  bool mono{false};
  /// Publish the frame-to-frame visual odometry on rt/dvslam/visual_odom (estimation/visual_odometry.hpp).
  bool publish_visual_odom{true};
  estimation::VisualMotionOptions visual;  ///< its motion estimation (YAML `visual: {...}`)
  int queue_depth{2};                      ///< pairs waiting beyond this are dropped (counted "overload")
  double pair_timeout_s{1.0};              ///< an image without its partner after this is dropped
  double odometry_history_s{10.0};
  /// A complete pair waits up to this long for the odometry to cover its stamp, so the tracking
  /// prediction interpolates instead of holding the newest sample; it is what makes two front-ends on
  /// different hosts (odometry arriving late over a link, or early) produce the same tracks.
  double max_odometry_wait_s{0.1};
  std::string frontend_config;                               ///< YAML file of vision::StereoFrontendOptions (optional)
  std::string features_topic{transport::topics::kFeatures};  ///< where the frames go (a reference front-end: its own)
  vision::StereoFrontendOptions frontend;                    ///< or inline: child `frontend`

  void load(core::ConfigNode& n);
};

class FeatureFrontend final : public service::Service {
 public:
  FeatureFrontend(const Options& opt, service::Context& ctx);
  int run(service::Context& ctx) override;

 private:
  /// The front-end of a calibration from a file (nullptr in camera_info mode: made once the infos arrived).
  std::unique_ptr<vision::StereoFrontend> frontend_from_file(service::Context& ctx) const;
  std::unique_ptr<vision::StereoFrontend> make_frontend(const vision::StereoCalibration& c, service::Context& ctx) const;
  runtime::PairingPolicy pairing_policy() const;

  Options opt_;
};

}  // namespace dvslam::feature_frontend
