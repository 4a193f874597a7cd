#pragma once
/// The feature front-end service's logic, without DDS (DESIGN.md "Services": thin services): stereo
/// pairing by stamp (timeouts, overload, the wait for the odometry to cover a pair), the tracking
/// prediction's choice (odometry, the front-end's own constant velocity, identity), the frame step
/// on one pair (out-of-order and unreadable images refused, track ids made unique across restarts),
/// and the bookkeeping (left images lost in transit). services/feature_frontend only subscribes,
/// feeds these and publishes.
#include <cstdint>
#include <deque>
#include <map>
#include <optional>
#include <string>
#include <vector>
#include <utility>

#include "dvslam/core/counters.hpp"
#include "dvslam/core/messages.hpp"
#include "dvslam/core/pose2.hpp"
#include "dvslam/core/pose_history.hpp"
#include "dvslam/core/error.hpp"
#include "dvslam/vision/frontend.hpp"

namespace dvslam::runtime {

/// Dead-reckoned poses by stamp, interpolated (for the front-end's motion prediction): the pose
/// history with the live policy — `keep_s` of samples, the newest held for 0.2 s past it (the odometry
/// lags the images by a few ms; the prediction only needs to be close).
using OdometryHistory = core::PoseHistory;
core::PoseHistoryOptions odometry_history_options(double keep_s);

/// Which motion the tracker predicts a pair with: the odometry's relative pose, the front-end's own
/// constant-velocity prior (StereoFrontend::process_predicted), or identity (odometry mode without
/// odometry: counted "no_odometry_prediction").
enum class PriorChoice { kOdometry, kPredicted, kIdentity };
/// The motion_prior option: "auto" (the odometry where it covers the pair, else the front-end's own
/// constant-velocity prior), "odometry" (identity where it does not cover), "visual" (always its own).
enum class MotionPrior { kAuto, kOdometry, kVisual };
/// Its YAML names.
inline const std::vector<std::pair<std::string, MotionPrior>> kMotionPriorNames{
    {"auto", MotionPrior::kAuto}, {"odometry", MotionPrior::kOdometry}, {"visual", MotionPrior::kVisual}};
/// `covered`: the odometry has poses at both stamps; `first`: the first pair.
PriorChoice choose_prior(MotionPrior mode, bool covered, bool first);
/// Whether a pair stamped `pair_stamp` should wait for odometry at all: never in "visual" mode; in
/// "auto" mode only while the odometry is live — a sample arrived (`newest`) and it is less than
/// `dropout_s` behind the pair (10 Hz odometry lags up to ~0.2 s) (a camera without wheel odometry,
/// or an odometry dropout, must not pay max_odometry_wait_s a frame: the queue overflowed and pairs
/// were dropped).
bool waits_for_odometry(MotionPrior mode, std::optional<core::TimeNs> newest, core::TimeNs pair_stamp, double dropout_s = 0.3);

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

struct PairingPolicy {
  bool mono{false};                     ///< a left image completes its pair (no right images)
  int queue_depth{2};                   ///< complete pairs beyond this are dropped (overload)
  double pair_timeout_s{1.0};           ///< an image without its partner after this is dropped (unpaired)
  MotionPrior motion_prior{MotionPrior::kAuto};  ///< waits_for_odometry
  double max_odometry_wait_s{0.1};      ///< pair_ready
};

/// An image as it arrived: its capture time (the camera's wall clock) and its arrival (steady clock).
struct ArrivedImage {
  core::Image image;
  core::TimeNs capture_wall_ns{0};
  core::TimeNs arrived_ns{0};
};

/// Left and right images by stamp until both of a pair are there.
class StereoPairer {
 public:
  explicit StereoPairer(PairingPolicy policy) : policy_(std::move(policy)) {}
  /// An image arrived; returns the left images lost in transit before it (0 for right images).
  std::uint64_t add(bool left, ArrivedImage image);
  /// Whether the oldest complete pair may be processed now (pair_ready under the policy).
  bool ready(std::optional<core::TimeNs> newest_odometry, core::TimeNs now_ns) const;
  /// Drops the images whose partner has not come within pair_timeout_s; returns how many.
  std::uint64_t drop_unpaired(core::TimeNs now_ns);
  struct Taken {
    std::optional<std::pair<ArrivedImage, ArrivedImage>> pair;  ///< left, right (monocular: an empty right)
    std::uint64_t overload{0};                                  ///< complete pairs dropped beyond queue_depth
  };
  /// If ready: the oldest complete pair, after dropping the ones beyond the queue; images older than
  /// it can never be completed and are forgotten.
  Taken take(std::optional<core::TimeNs> newest_odometry, core::TimeNs now_ns);
  std::size_t waiting() const { return lefts_.size() + rights_.size(); }

 private:
  PairingPolicy policy_;
  std::map<core::TimeNs, ArrivedImage> lefts_, rights_;
  StreamGapCounter left_gaps_;
};

/// The front-end on one pair after another: the prediction from the odometry (or its own prior), the
/// frame's stamp order, the track-id offset, the timing fields. Counts on `counters`: rejected.<kind>
/// (unreadable image, out_of_order, a front-end error), visual_prior, no_odometry_prediction,
/// odometry_late.
class PairProcessor {
 public:
  /// `id_base` is added to every track id (unique across restarts of the service: its start time);
  /// `mono`: the left images only (the right of each pair is not read).
  PairProcessor(vision::StereoFrontend& frontend, MotionPrior motion_prior, bool mono, std::uint64_t id_base)
      : frontend_(frontend), motion_prior_(motion_prior), mono_(mono), id_base_(id_base) {}
  /// The feature frame of (left, right), or the error it was refused with (counted).
  core::Result<core::FeatureFrame> process(const ArrivedImage& left, const ArrivedImage& right, const OdometryHistory& odometry,
                                           core::ServiceCounters& counters);
  /// The same on decoded 8-bit images (`right` unused when monocular): what the offline runner has.
  core::Result<core::FeatureFrame> process(const cv::Mat& left, const cv::Mat& right, core::TimeNs stamp, core::TimeNs capture_wall_ns,
                                           const OdometryHistory& odometry, core::ServiceCounters& counters);

 private:
  vision::StereoFrontend& frontend_;
  MotionPrior motion_prior_;
  bool mono_;
  std::uint64_t id_base_;
  std::optional<core::TimeNs> prev_stamp_;
};

}  // namespace dvslam::runtime
