#include "dvslam/vision/image.hpp"

#include <opencv2/imgproc.hpp>

#include <string>

namespace dvslam::vision {

core::Result<cv::Mat> to_gray_mat(const core::Image& im) {
  int channels = 0, code = -1;
  if (im.encoding == "mono8") {
    channels = 1;
  } else if (im.encoding == "bgr8") {
    channels = 3;
    code = cv::COLOR_BGR2GRAY;
  } else if (im.encoding == "rgb8") {
    channels = 3;
    code = cv::COLOR_RGB2GRAY;
  } else if (im.encoding == "bgra8") {
    channels = 4;
    code = cv::COLOR_BGRA2GRAY;
  } else if (im.encoding == "rgba8") {
    channels = 4;
    code = cv::COLOR_RGBA2GRAY;
  } else {
    return core::make_error("bad_image",
                            "unsupported encoding '" + im.encoding + "' (mono8, bgr8, rgb8, bgra8, rgba8)");
  }
  if (im.width == 0 || im.height == 0) return core::make_error("bad_image", "empty image");
  if (im.step < im.width * static_cast<std::uint32_t>(channels))
    return core::make_error("bad_image", "step " + std::to_string(im.step) + " < width × channels");
  if (im.data.size() < static_cast<std::size_t>(im.step) * im.height)
    return core::make_error("bad_image", "data has " + std::to_string(im.data.size()) +
                                             " bytes, need step × height = " +
                                             std::to_string(static_cast<std::size_t>(im.step) * im.height));
  cv::Mat view(static_cast<int>(im.height), static_cast<int>(im.width), CV_8UC(channels),
               const_cast<std::uint8_t*>(im.data.data()), im.step);
  if (code < 0) return view;
  cv::Mat gray;
  cv::cvtColor(view, gray, code);
  return gray;
}

core::Result<core::Image> to_image(const cv::Mat& gray, const core::Header& header) {
  if (gray.empty() || gray.type() != CV_8UC1)
    return core::make_error("bad_image", "to_image: expected a non-empty CV_8UC1 image");
  core::Image im;
  im.header = header;
  im.width = static_cast<std::uint32_t>(gray.cols);
  im.height = static_cast<std::uint32_t>(gray.rows);
  im.encoding = "mono8";
  im.step = im.width;
  im.data.resize(static_cast<std::size_t>(im.step) * im.height);
  for (int r = 0; r < gray.rows; ++r)
    std::copy(gray.ptr<std::uint8_t>(r), gray.ptr<std::uint8_t>(r) + gray.cols,
              im.data.data() + static_cast<std::size_t>(r) * im.step);
  return im;
}

}  // namespace dvslam::vision
