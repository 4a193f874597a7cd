#pragma once
/// Integral image (summed-area table) of an 8-bit grayscale image: the basis of SURF's box filters
/// (ALGORITHMS.md §7). Pixel (x, y): x = column (right), y = row (down); pixel centres at integers.
#include <opencv2/core.hpp>

#include <cstddef>
#include <cstdint>
#include <vector>

#include "dvslam/core/error.hpp"

namespace dvslam::vision {

/// S(x, y) = Σ_{x' < x, y' < y} I(x', y'), a (W+1)×(H+1) table of uint32.
/// Why uint32 and modular arithmetic: a box sum is a difference of four entries, and unsigned
/// wrap-around makes that difference exact whenever the true box sum fits in 32 bits (any box of fewer
/// than 16.8 M pixels), whatever the image size; integer adds also vectorize, floats would lose
/// precision beyond 2^24 (a 752×480 frame sums to ≈ 9·10^7).
class IntegralImage {
 public:
  IntegralImage() = default;

  /// (Re)computes the table from a CV_8UC1 image, reusing the buffer. Error "bad_image" for an empty
  /// image or another type.
  core::Status compute(const cv::Mat& gray);

  int width() const { return w_; }   ///< image width (px); the table has width() + 1 columns
  int height() const { return h_; }  ///< image height (px); the table has height() + 1 rows
  std::ptrdiff_t stride() const { return static_cast<std::ptrdiff_t>(w_) + 1; }  ///< entries per table row
  const std::uint32_t* data() const { return data_.data(); }
  /// Pointer to table row y (0 ≤ y ≤ height()).
  const std::uint32_t* row(int y) const { return data_.data() + static_cast<std::ptrdiff_t>(y) * stride(); }
  std::uint32_t at(int x, int y) const { return row(y)[x]; }

  /// Sum of the pixels with x in [x0, x1) and y in [y0, y1). Requires 0 ≤ x0 ≤ x1 ≤ W, 0 ≤ y0 ≤ y1 ≤ H.
  std::int64_t box(int x0, int y0, int x1, int y1) const {
    const std::uint32_t s = at(x1, y1) - at(x0, y1) - at(x1, y0) + at(x0, y0);
    return static_cast<std::int64_t>(s);
  }
  /// Same, with the rectangle clipped to the image first (0 when the clipped rectangle is empty).
  std::int64_t box_clipped(int x0, int y0, int x1, int y1) const;

 private:
  int w_{0}, h_{0};
  std::vector<std::uint32_t> data_;
};

}  // namespace dvslam::vision
