#include "dvslam/vision/integral_image.hpp"

#include <algorithm>
#include <string>

namespace dvslam::vision {

core::Status IntegralImage::compute(const cv::Mat& gray) {
  if (gray.empty()) return core::make_error("bad_image", "integral image: empty image");
  if (gray.type() != CV_8UC1)
    return core::make_error("bad_image", "integral image: expected an 8-bit single-channel image (CV_8UC1), got type " +
                                             std::to_string(gray.type()));
  w_ = gray.cols;
  h_ = gray.rows;
  data_.resize(static_cast<std::size_t>(stride()) * static_cast<std::size_t>(h_ + 1));  // reused: no zero fill
  std::fill(data_.begin(), data_.begin() + stride(), 0u);                               // row 0
  // Per row: the running sum (a serial chain of adds), then the row above added (vectorized).
  for (int y = 0; y < h_; ++y) {
    const std::uint8_t* src = gray.ptr<std::uint8_t>(y);
    const std::uint32_t* above = row(y);
    std::uint32_t* out = data_.data() + static_cast<std::ptrdiff_t>(y + 1) * stride();
    std::uint32_t run = 0;
    out[0] = 0;
    for (int x = 0; x < w_; ++x) {
      run += src[x];
      out[x + 1] = run;
    }
    for (int x = 1; x <= w_; ++x) out[x] += above[x];
  }
  return core::Ok{};
}

std::int64_t IntegralImage::box_clipped(int x0, int y0, int x1, int y1) const {
  x0 = std::clamp(x0, 0, w_);
  x1 = std::clamp(x1, 0, w_);
  y0 = std::clamp(y0, 0, h_);
  y1 = std::clamp(y1, 0, h_);
  if (x1 <= x0 || y1 <= y0) return 0;
  return box(x0, y0, x1, y1);
}

}  // namespace dvslam::vision
