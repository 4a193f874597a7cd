#pragma once
/// Planar poses by stamp, interpolated: the one pose history of the system (the front-end's motion
/// prediction live and offline, the estimator's start at the ground truth). Between two samples x and
/// y are linear and θ follows the shorter arc (θa + f·wrap(θb − θa)); what happens outside the
/// samples, how much is kept, and whether θ is wrapped are options, so each user states its policy
/// instead of carrying its own copy of the interpolation.
#include <cstddef>
#include <deque>
#include <limits>
#include <optional>
#include <utility>

#include "dvslam/core/pose2.hpp"
#include "dvslam/core/se3.hpp"
#include "dvslam/core/time.hpp"

namespace dvslam::core {

struct PoseHistoryOptions {
  std::size_t capacity{std::numeric_limits<std::size_t>::max()};  ///< samples kept at most (oldest dropped)
  double keep_s{std::numeric_limits<double>::infinity()};         ///< samples older than newest − keep_s dropped
  /// Past the newest sample: hold it for this long (a prediction only needs to be close; the live
  /// front-end's odometry lags the images by a few ms). 0: nothing past the newest.
  double hold_ahead_s{0.0};
  /// Outside the samples (either end): the nearest one if it is at most this far (ground truth at a
  /// stamp just outside its stream). 0: none.
  TimeNs nearest_ns{0};
  bool wrap_heading{false};   ///< the interpolated θ wrapped to (−π, π]
  bool reject_nonfinite{false};  ///< a sample with NaN/Inf is not added
};

class PoseHistory {
 public:
  explicit PoseHistory(PoseHistoryOptions options = {}) : opt_(options) {}
  /// Adds a sample; one not newer than the newest (or non-finite, if so configured) is ignored: false.
  bool add(TimeNs t, const Pose2& pose);
  /// The pose at t under the options; nullopt where the history does not cover t.
  std::optional<Pose2> at(TimeNs t) const;
  /// T_prev_curr: the pose at t_curr in the robot frame at t_prev; nullopt if either is not covered.
  std::optional<Isometry3> relative(TimeNs t_prev, TimeNs t_curr) const;
  std::size_t size() const { return samples_.size(); }
  bool empty() const { return samples_.empty(); }
  std::optional<TimeNs> newest() const { return empty() ? std::nullopt : std::optional<TimeNs>(samples_.back().first); }
  std::optional<TimeNs> oldest() const { return empty() ? std::nullopt : std::optional<TimeNs>(samples_.front().first); }
  void clear() { samples_.clear(); }

 private:
  PoseHistoryOptions opt_;
  std::deque<std::pair<TimeNs, Pose2>> samples_;  ///< stamp order
};

}  // namespace dvslam::core
