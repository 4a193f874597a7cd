// SURF (ALGORITHMS.md §7), constants of Bay et al. 2008 — see surf.hpp for where OpenSURF and OpenCV
// differ. This file: the options, the Surf object and its entry points; the Fast-Hessian detector is in
// surf_detector.cpp, orientation assignment and the descriptors in surf_descriptor.cpp.
#include "dvslam/vision/surf.hpp"

#include <opencv2/imgproc.hpp>

#include <memory>
#include <string>

#include "dvslam/vision/thread_pool.hpp"
#include "surf_internal.hpp"

namespace dvslam::vision {

void SurfOptions::load(core::ConfigNode& n) {
  n.get("hessian_threshold", hessian_threshold, core::Range{0.0, 1e9});
  n.get("octaves", octaves, core::Range{1, 6});
  n.get("intervals", intervals, core::Range{3, 8});
  n.get("initial_step", initial_step, core::Range{1, 8});
  n.get("max_features", max_features, core::Range{0, 1e7});
  n.get("grid_cols", grid_cols, core::Range{1, 256});
  n.get("grid_rows", grid_rows, core::Range{1, 256});
  n.get("upright", upright);
  n.get("threads", threads, core::Range{1, 256});
  n.get("fine_layer", fine_layer);
  std::string layout = descriptor == Layout::kModified ? "msurf" : "bay";
  n.get("descriptor", layout, {"msurf", "bay"});
  descriptor = layout == "msurf" ? Layout::kModified : Layout::kBay;
  n.get("subpixel_descriptor", subpixel_descriptor);
  n.get("interpolation_moves", interpolation_moves, core::Range{0, 5});
  n.get("extended", extended);
  n.get("max_peak_width", max_peak_width, core::Range{0.0, 1e6});
  n.get("upsample", upsample, core::Range{1.0, 4.0});
}

Surf::Surf(SurfOptions options) : options_(options), ws_(std::make_unique<Workspace>()) {
  auto bad = [](const std::string& key, const std::string& why) { throw core::ConfigError("<SurfOptions>", key, why); };
  if (!(options_.hessian_threshold >= 0)) bad("hessian_threshold", "must be ≥ 0");
  if (options_.octaves < 1 || options_.octaves > 6) bad("octaves", "must be in [1, 6]");
  if (options_.intervals < 3 || options_.intervals > 8) bad("intervals", "must be in [3, 8]");
  if (options_.initial_step < 1 || options_.initial_step > 8) bad("initial_step", "must be in [1, 8]");
  if (options_.max_features < 0) bad("max_features", "must be ≥ 0");
  if (options_.grid_cols < 1 || options_.grid_rows < 1) bad("grid_cols", "grid must be at least 1×1");
  if (options_.threads < 1) bad("threads", "must be ≥ 1");
  if (options_.interpolation_moves < 0 || options_.interpolation_moves > 5) bad("interpolation_moves", "must be in [0, 5]");
  if (!(options_.max_peak_width >= 0)) bad("max_peak_width", "must be ≥ 0");
  if (!(options_.upsample >= 1.0 && options_.upsample <= 4.0)) bad("upsample", "must be in [1, 4]");
  if (options_.threads > 1) pool_ = std::make_unique<ThreadPool>(options_.threads);
}

Surf::~Surf() = default;
Surf::Surf(Surf&&) noexcept = default;
Surf& Surf::operator=(Surf&&) noexcept = default;

core::Status Surf::prepare(const cv::Mat& image) {
  if (image.empty()) return core::make_error("bad_image", "SURF: empty image");
  const cv::Mat* gray = &image;
  if (image.type() == CV_8UC3) {
    cv::cvtColor(image, gray_, cv::COLOR_BGR2GRAY);
    gray = &gray_;
  } else if (image.type() == CV_8UC4) {
    cv::cvtColor(image, gray_, cv::COLOR_BGRA2GRAY);
    gray = &gray_;
  } else if (image.type() != CV_8UC1) {
    return core::make_error("bad_image", "SURF: unsupported image type " + std::to_string(image.type()) +
                                             " (expected 8-bit gray, BGR or BGRA)");
  }
  if (image.cols < 16 || image.rows < 16)
    return core::make_error(
        "bad_image", "SURF: image too small (" + std::to_string(image.cols) + "x" + std::to_string(image.rows) + ")");
  if (auto st = ii_.compute(*gray); !st) return st;
  if (options_.upsample > 1.0) {
    cv::resize(*gray, up_, cv::Size(), options_.upsample, options_.upsample, cv::INTER_LINEAR);
    return ii_up_.compute(up_);
  }
  return core::Ok{};
}

core::Result<std::vector<Keypoint>> Surf::detect(const cv::Mat& image) {
  if (auto st = prepare(image); !st) return st.error();
  return detect_on_integral();
}

core::Result<FeatureSet> Surf::detect_and_describe(const cv::Mat& image) {
  if (auto st = prepare(image); !st) return st.error();
  FeatureSet fs;
  fs.keypoints = detect_on_integral();
  describe(ii_, fs.keypoints, fs.descriptors, &fs.extended);
  return fs;
}

}  // namespace dvslam::vision
