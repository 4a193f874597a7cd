#include "dvslam/runtime/keyframe_policy.hpp"

#include <cmath>

namespace dvslam::runtime {

bool KeyframePolicy::candidate(const std::optional<core::Pose2>& pose) {
  ++frames_;
  bool keyframe = frames_ % static_cast<std::uint64_t>(opt_.every) == 1 || opt_.every == 1;
  if (opt_.travel_m > 0 && pose && last_keyframe_pose_ &&
      std::hypot(pose->x - last_keyframe_pose_->x, pose->y - last_keyframe_pose_->y) >= opt_.travel_m)
    keyframe = true;
  return keyframe;
}

}  // namespace dvslam::runtime
