#pragma once
/// Conversions between core::Image (sensor_msgs/Image) and cv::Mat.
#include <opencv2/core.hpp>

#include "dvslam/core/error.hpp"
#include "dvslam/core/messages.hpp"

namespace dvslam::vision {

/// An 8-bit gray cv::Mat for a mono8 / bgr8 / rgb8 / bgra8 / rgba8 image (mono8: a header over the
/// message's data, no copy — keep the message alive). Errors "bad_image" for other encodings,
/// inconsistent step/size or short data.
core::Result<cv::Mat> to_gray_mat(const core::Image& image);

/// A mono8 core::Image holding a copy of an 8-bit single-channel cv::Mat.
core::Result<core::Image> to_image(const cv::Mat& gray, const core::Header& header);

}  // namespace dvslam::vision
