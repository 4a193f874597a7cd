#pragma once
/// Top view of a world (`dvslam-world preview`): floor, walls, pillars, posters, landmarks, the
/// robot's route (with the start and the driving direction) and the moving objects' paths.
#include <opencv2/core.hpp>

#include "dvslam/sim/world.hpp"

namespace dvslam::sim {

struct PreviewOptions {
  double pixels_per_metre{50};  ///< scale of the drawing
  int margin_px{30};
  bool landmarks{true};
  bool route{true};
  bool objects{true};
};

/// A CV_8UC3 (BGR) image; x to the right, y up (W seen from above).
cv::Mat render_preview(const World& world, const PreviewOptions& options = {});

}  // namespace dvslam::sim
