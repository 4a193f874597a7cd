#pragma once
/// The place-recognition service's keyframe policy, without DDS: which frames become keyframe
/// candidates (every `every`-th frame, or after `travel_m` of odometry travel since the last keyframe),
/// and whether a candidate at a place just recognized (a verified match since the last candidate) is
/// skipped, so that the database keeps its old keyframes of the place instead of duplicating them.
#include <cstdint>
#include <optional>

#include "dvslam/core/pose2.hpp"

namespace dvslam::runtime {

struct KeyframePolicyOptions {
  int every{5};                ///< every N-th frame is a candidate (1: all)
  double travel_m{0.0};        ///< ... and any frame this far (odometry) from the last keyframe (0: off)
  bool skip_revisits{false};   ///< skip candidates after a verified match (the database may refuse)
};

class KeyframePolicy {
 public:
  explicit KeyframePolicy(KeyframePolicyOptions options) : opt_(options) {}
  /// A frame arrived, with the odometry pose if there is one: is it a keyframe candidate?
  bool candidate(const std::optional<core::Pose2>& pose);
  /// A query verified a match (the robot is at a known place).
  void matched() { revisit_ = true; }
  /// Whether the candidate should be offered to the database as a revisit to skip.
  bool skip_revisit() const { return opt_.skip_revisits && revisit_; }
  /// The candidate was skipped as a revisit (it counts as the last keyframe for the travel).
  void skipped(const std::optional<core::Pose2>& pose) {
    last_keyframe_pose_ = pose;
    revisit_ = false;
  }
  /// The candidate is offered to the database as a keyframe; `added`: the database took it.
  void offered(const std::optional<core::Pose2>& pose, bool added) {
    revisit_ = false;
    if (added) last_keyframe_pose_ = pose;
  }

 private:
  KeyframePolicyOptions opt_;
  std::uint64_t frames_{0};
  std::optional<core::Pose2> last_keyframe_pose_;
  bool revisit_{false};  ///< a verified match since the previous keyframe candidate
};

}  // namespace dvslam::runtime
