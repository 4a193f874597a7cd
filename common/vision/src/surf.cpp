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

Surf::Surf(SurfOptions options) : options_(options), ws_(std::make_unique<Workspace>()) {
  core::check_options(options_, "surf");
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
