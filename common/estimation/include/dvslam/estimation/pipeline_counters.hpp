#pragma once
/// The counters of SlamPipeline and of its parts (odometry_controls.hpp, landmark_map.hpp), in one
/// struct: the pipeline owns it and hands it to its parts with each call.
#include <cstdint>

namespace dvslam::estimation {

/// Counters of the pipeline (mirrored on the status topic by the service).
struct PipelineCounters {
  std::uint64_t frames{0}, odometry{0}, odometry_out_of_order{0}, odometry_gaps{0}, extrapolated{0};
  std::uint64_t frames_out_of_order{0}, place_matches{0}, aliases{0};
  std::uint64_t archived{0}, reactivated{0}, merged{0}, culled{0}, aliases_expired{0};
  std::uint64_t restarted{0};  ///< archived landmarks re-initialized from their own track (same_track_return)
  std::uint64_t frames_dropped_no_odometry{0};  ///< beyond the odometry too long, or inside an odometry gap
  std::uint64_t visual_motion{0};         ///< frames predicted by the visual motion
  std::uint64_t visual_motion_failed{0};  ///< ... whose visual motion failed (constant velocity used)
  std::uint64_t visual_fallback{0};       ///< frames the wheel odometry did not cover (visual_fallback)
  std::uint64_t constant_velocity{0};     ///< frames predicted at constant velocity
};

}  // namespace dvslam::estimation
