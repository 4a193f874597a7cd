#pragma once
/// feature_frontend: stereo image pairs (+ odometry for the motion prediction) → SURF features, stereo
/// 3D points with covariance, tracks and moving-object labels → dvslam_msgs/FeatureFrame on
/// rt/dvslam/features. Runs on the robot (ship features, not images, over a thin link) or on the
/// backend. The calibration comes from the camera_info topics (ROS stereo convention), a file, or a
/// synthetic world; the left camera's pose on the robot (T_B_L) from the config or the world.
#include <deque>
#include <memory>
#include <optional>
#include <string>

#include "dvslam/core/config.hpp"
#include "dvslam/core/pose2.hpp"
#include "dvslam/estimation/visual_motion.hpp"
#include "dvslam/service/service.hpp"
#include "dvslam/transport/topics.hpp"
#include "dvslam/vision/frontend.hpp"

namespace dvslam::feature_frontend {

struct Options {
  /// camera_info (from the topics) | world:<name> | a calibration file (vision::load_stereo_calibration).
  std::string calibration{"camera_info"};
  /// Left camera in the robot frame, 12 numbers row-major 3×4 (camera_info mode); empty: `T_B_L_world`.
  std::vector<double> T_B_L;
  std::string T_B_L_world{"office_loop"};  ///< take T_B_L from this world's rig when T_B_L is empty
  /// Where T_B_L comes from in camera_info mode: "config" (T_B_L / T_B_L_world) or "camera" (the
  /// camera's latched rt/dvslam/camera/extrinsics: KITTI's mounting is estimated by camera_capture).
  std::string T_B_L_from{"config"};
  /// The tracking prediction: "auto" (the odometry where it covers the pair, else the front-end's own
  /// constant-velocity prior of its last ego-motion: a camera without wheel odometry, or a dropout),
  /// "odometry" (odometry only; identity when it does not cover) or "visual" (always its own prior,
  /// never waits for odometry).
  std::string motion_prior{"auto"};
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

/// Dead-reckoned poses by stamp, interpolated (for the front-end's motion prediction).
class OdometryHistory {
 public:
  void add(core::TimeNs t, const core::Pose2& p, double keep_s);
  std::optional<core::Pose2> at(core::TimeNs t) const;
  std::size_t size() const { return poses_.size(); }
  /// Stamp of the newest sample (nullopt when empty).
  std::optional<core::TimeNs> newest() const {
    return poses_.empty() ? std::nullopt : std::optional<core::TimeNs>(poses_.back().first);
  }

 private:
  std::deque<std::pair<core::TimeNs, core::Pose2>> poses_;
};

/// Which motion the tracker predicts a pair with: the odometry's relative pose, the front-end's own
/// constant-velocity prior (StereoFrontend::process_predicted), or identity (odometry mode without
/// odometry: counted "no_odometry_prediction").
enum class PriorChoice { kOdometry, kPredicted, kIdentity };
/// `mode`: Options::motion_prior; `covered`: the odometry has poses at both stamps; `first`: the first pair.
PriorChoice choose_prior(const std::string& mode, bool covered, bool first);
/// Whether a pair stamped `pair_stamp` should wait for odometry at all: never in "visual" mode; in
/// "auto" mode only while the odometry is live — a sample arrived (`newest`) and it is less than
/// `dropout_s` behind the pair (10 Hz odometry lags up to ~0.2 s) (a camera without wheel odometry, or an odometry dropout, must not pay
/// max_odometry_wait_s a frame: the queue overflowed and pairs were dropped).
bool waits_for_odometry(const std::string& mode, std::optional<core::TimeNs> newest, core::TimeNs pair_stamp, double dropout_s = 0.3);

/// Whether the oldest complete stereo pair may be processed now: the queue overflows (more than
/// `queue_depth` complete pairs: never wait), the odometry covers its stamp (`newest_odometry` ≥
/// `pair_stamp`: the tracking prediction interpolates), or it has waited `max_wait_s` since its later
/// image arrived (then the prediction holds the newest sample, counted `odometry_late`).
bool pair_ready(std::size_t complete_pairs, int queue_depth, core::TimeNs pair_stamp, core::TimeNs arrived_ns,
                std::optional<core::TimeNs> newest_odometry, core::TimeNs now_ns, double max_wait_s);

/// Frames lost before they reached us (a lossy or partitioned link, an overloaded camera): counted
/// from the gaps between the stamps of a periodic stream. The period is learned as the smallest
/// interval seen (a lost frame only ever makes an interval longer).
class StreamGapCounter {
 public:
  /// The number of frames missing between the previous stamp and this one (0 for the first, for a
  /// regular interval and for a stamp that is not newer).
  std::uint64_t missing(core::TimeNs stamp_ns);
  core::TimeNs period_ns() const { return period_; }

 private:
  core::TimeNs last_{0};
  bool has_last_{false};
  core::TimeNs period_{0};
};

class FeatureFrontend final : public service::Service {
 public:
  FeatureFrontend(const Options& opt, service::Context& ctx);
  int run(service::Context& ctx) override;

 private:
  Options opt_;
};

}  // namespace dvslam::feature_frontend
