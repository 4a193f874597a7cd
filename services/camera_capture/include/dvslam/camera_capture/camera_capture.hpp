#pragma once
/// camera_capture: publishes stereo (or mono) 8-bit images on rt/dvslam/camera/{left,right}/image_raw
/// with ROS-style camera_info (K, D of the raw cameras; R, P of the rectification — so a front-end
/// elsewhere can rectify without the robot's calibration file), the camera's mounting in the robot
/// frame on rt/dvslam/camera/extrinsics when the source knows it, and the source's ground truth on
/// rt/dvslam/ground_truth/pose when it has one (the robot frame B in W; KITTI: W = B at frame 0).
/// Sources: synthetic (the rendered world), euroc, kitti, folder (image folders + a calibration),
/// video (a file, OpenCV VideoCapture) and v4l2 (a device). Pacing: real time (rate × the source's
/// clock, with the launcher's common epoch) or "consumer": the next frame once the front-end has
/// published features for the previous one.
#include <memory>
#include <optional>
#include <string>

#include <opencv2/core.hpp>

#include "dvslam/core/options.hpp"
#include "dvslam/core/config.hpp"
#include "dvslam/core/messages.hpp"
#include "dvslam/service/service.hpp"
#include "dvslam/service/camera_info.hpp"
#include "dvslam/vision/calibration.hpp"

namespace dvslam::camera_capture {

struct Options {
  enum class Source { kSynthetic, kEuroc, kKitti, kFolder, kVideo, kV4l2 };
  static inline const core::EnumNames<Source> kSourceNames{{"synthetic", Source::kSynthetic}, {"euroc", Source::kEuroc},
                                                           {"kitti", Source::kKitti},         {"folder", Source::kFolder},
                                                           {"video", Source::kVideo},         {"v4l2", Source::kV4l2}};
  enum class Extrinsics { kGround, kCalibration };
  enum class Layout { kMono, kSideBySide };
  enum class Pace { kRealtime, kConsumer };
  Source source{Source::kSynthetic};  ///< synthetic | euroc | kitti | folder | video | v4l2
  std::string world{"office_loop"}; ///< synthetic: world name or YAML
  int laps{0};                      ///< synthetic: laps (0: the world's default)
  double seconds{0};                ///< stop after this much source time (0: the whole source)
  bool moving_objects{true};        ///< synthetic: render the moving objects
  double noise_sigma{0};            ///< synthetic: pixel noise (gray levels)
  double frame_rate{0};             ///< Hz; 0: the source's own (world camera rate, dataset stamps, video fps)
  std::string path;                 ///< euroc: mav0 folder; kitti: sequence folder; folder: left folder; video: file
  std::string right_path;           ///< folder: right image folder (empty: mono)
  std::string calibration;          ///< folder/video/v4l2/kitti: calibration file (datasets::load_stereo_calibration)
  /// kitti: the camera's mounting published on rt/dvslam/camera/extrinsics (the front-end's
  /// `T_B_L_from: camera`, the evaluator's camera poses): "ground" (the road plane of the first pair) or
  /// "calibration" (the raw layout's OXTS/IMU frame; the ground plane without it).
  Extrinsics extrinsics{Extrinsics::kGround};
  int device{0};                    ///< v4l2: device index
  Layout layout{Layout::kMono};     ///< video/v4l2: mono | side_by_side
  double rate{1.0};                 ///< replay speed (1 = real time)
  Pace pace{Pace::kRealtime};       ///< realtime | consumer
  double start_delay_s{0};
  double consumer_timeout_s{2.0};   ///< consumer pacing: give up waiting for the front-end after this
  bool publish_ground_truth{true};

  void load(core::ConfigNode& n);
};

/// One captured frame.
struct Capture {
  core::TimeNs stamp_ns{0};
  cv::Mat left, right;  ///< CV_8UC1; right empty for mono
  std::optional<core::PoseWithCovarianceStamped> ground_truth;
};

class Source {
 public:
  virtual ~Source() = default;
  /// The next frame (blocks for real-time sources), nullopt at the end of the input.
  virtual std::optional<Capture> next() = 0;
  /// Source time of the next frame relative to its first one (for pacing); nullopt for live devices.
  virtual std::optional<core::TimeNs> next_relative_time() const = 0;
  virtual const vision::StereoCalibration& calibration() const = 0;
  virtual bool stereo() const { return true; }
  /// The left camera in the robot frame, when the source knows it (synthetic: the world's rig; kitti:
  /// Options::extrinsics); published latched on rt/dvslam/camera/extrinsics.
  virtual std::optional<core::Isometry3> mounting() const { return std::nullopt; }
};

std::unique_ptr<Source> make_source(const Options& opt, service::Context& ctx);

class CameraCapture final : public service::Service {
 public:
  CameraCapture(const Options& opt, service::Context& ctx);
  int run(service::Context& ctx) override;

 private:
  Options opt_;
};

}  // namespace dvslam::camera_capture
