#pragma once
/// The estimator service's `map: {load: FILE, mode: localize}` session (issue 20), without DDS: a
/// localization::Localizer in the loaded map, fed the service's odometry and feature frames, producing
/// what it publishes — a pose in the map frame for every frame that has one, diagnostics for every
/// frame (with the tracking state and its reason), the fixed map every `map_every` frames — and
/// counting state changes on the status topic (tracking.relocalized, tracking.lost).
///
/// Starts without an initial pose (state `initializing`, no pose published) and relocalizes from the
/// frames. The motion between frames comes from the wheel odometry (nav_msgs/Odometry, dead-reckoned
/// with its covariance: localization::odometry_increment); a frame newer than the odometry waits for
/// it up to `odometry_wait_ns` of the caller's clock, then is processed with no motion and the
/// `no_odometry_sigma` per frame (counted localize.no_odometry).
#include <deque>
#include <memory>
#include <optional>
#include <spdlog/logger.h>
#include <string>
#include <vector>

#include "dvslam/core/counters.hpp"
#include "dvslam/core/messages.hpp"
#include "dvslam/core/pose_history.hpp"
#include "dvslam/core/time.hpp"
#include "dvslam/localization/localizer.hpp"

namespace dvslam::runtime {

struct LocalizationSessionOptions {
  std::string instance{"ekf"};
  std::string frame_id{"map"};
  localization::LocalizerOptions localizer;
  int map_every{20};  ///< frames between map messages (the loaded map; 0: never)
  core::TimeNs odometry_wait_ns{300'000'000};
  Eigen::Vector3d no_odometry_sigma{0.3, 0.3, 0.2};  ///< per frame without odometry (m, m, rad)
};

struct LocalizationOutput {
  std::vector<core::PoseWithCovarianceStamped> poses;
  std::vector<core::EstimatorDiagnostics> diagnostics;  ///< one per frame processed (also without a pose)
  std::vector<core::LandmarkArray> maps;
};

class LocalizationSession {
 public:
  LocalizationSession(LocalizationSessionOptions options, std::shared_ptr<const localization::LocalizationMap> map,
                      core::ServiceCounters& counters, std::shared_ptr<spdlog::logger> log);
  void add_odometry(const core::Odometry& odometry);
  /// One turn: `frame` (if any) joins the queue; every queued frame the odometry covers (or that waited
  /// long enough) is processed.
  LocalizationOutput step(std::optional<core::FeatureFrame> frame, core::TimeNs now_ns);
  /// The end of the stream: every queued frame processed now.
  LocalizationOutput finish();
  localization::TrackingState state() const { return localizer_.state(); }
  std::uint64_t frames() const { return frames_; }

 private:
  struct OdometrySample {
    core::Pose2 pose;
    Eigen::Matrix3d P;
  };
  /// The dead-reckoned pose at t (core::PoseHistory: interpolated) with the covariance of the first
  /// sample at or after t; nullopt outside the odometry held.
  std::optional<OdometrySample> odometry_at(core::TimeNs t) const;
  void process(const core::FeatureFrame& frame, LocalizationOutput& out);
  core::LandmarkArray map_message(const core::Header& h) const;

  LocalizationSessionOptions opt_;
  std::shared_ptr<const localization::LocalizationMap> map_;
  core::ServiceCounters& counters_;
  std::shared_ptr<spdlog::logger> log_;
  localization::Localizer localizer_;
  core::PoseHistory odometry_{history_options()};
  std::deque<std::pair<core::TimeNs, Eigen::Matrix3d>> covariances_;  ///< of the same samples
  static core::PoseHistoryOptions history_options() {
    core::PoseHistoryOptions o;
    o.capacity = 2000;  // 20 s at 100 Hz
    o.wrap_heading = true;
    o.reject_nonfinite = true;
    return o;
  }
  struct Queued {
    core::FeatureFrame frame;
    core::TimeNs arrived;
  };
  std::deque<Queued> queue_;
  std::optional<OdometrySample> last_odometry_;  ///< at the previous frame
  std::optional<core::TimeNs> last_stamp_;
  localization::TrackingState last_state_{localization::TrackingState::kInitializing};
  std::uint64_t frames_{0};
};

}  // namespace dvslam::runtime
