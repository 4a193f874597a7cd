#pragma once
/// Helpers shared by the vision unit tests: the real images in ../shared/data and synthetic images.
#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include "test_support.hpp"

namespace dvslam::vision::testing {

/// Sorted image files of a EuRoC camera ("cam0" / "cam1") in the micro excerpt.
inline std::vector<std::string> euroc_frames(const std::string& cam) {
  std::vector<std::string> out;
  const auto dir = dvslam::test::data_path("euroc_v101_micro/mav0/" + cam + "/data");
  if (!std::filesystem::is_directory(dir)) return out;
  for (const auto& e : std::filesystem::directory_iterator(dir))
    if (e.path().extension() == ".png") out.push_back(e.path().string());
  std::sort(out.begin(), out.end());
  return out;
}

/// A gray image that must exist (fails the test otherwise: CI has the data).
inline cv::Mat load_gray(const std::string& path) {
  cv::Mat im = cv::imread(path, cv::IMREAD_GRAYSCALE);
  EXPECT_FALSE(im.empty()) << "cannot read " << path;
  return im;
}

inline cv::Mat euroc_image(int index, const std::string& cam = "cam0") {
  const auto f = euroc_frames(cam);
  EXPECT_GT(static_cast<int>(f.size()), index) << "EuRoC excerpt missing under " << dvslam::test::data_dir();
  if (static_cast<int>(f.size()) <= index) return {};
  return load_gray(f[static_cast<std::size_t>(index)]);
}

inline std::string kitti(const std::string& rel) { return dvslam::test::data_path("kitti_snippets/" + rel); }

/// A Gaussian blob of standard deviation sigma (px) centred at (x0, y0): background + amplitude·g.
inline cv::Mat gaussian_blob(int w, int h, double x0, double y0, double sigma, double background, double amplitude) {
  cv::Mat im(h, w, CV_8UC1);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const double r2 = (x - x0) * (x - x0) + (y - y0) * (y - y0);
      im.at<std::uint8_t>(y, x) =
          cv::saturate_cast<std::uint8_t>(background + amplitude * std::exp(-r2 / (2 * sigma * sigma)));
    }
  return im;
}

inline cv::Mat random_image(int w, int h, unsigned seed) {
  cv::Mat im(h, w, CV_8UC1);
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> u(0, 255);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) im.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>(u(rng));
  return im;
}

inline cv::Mat add_noise(const cv::Mat& im, double sigma, unsigned seed) {
  cv::Mat noise(im.size(), CV_32F), f;
  cv::RNG rng(seed);
  rng.fill(noise, cv::RNG::NORMAL, 0.0, sigma);
  im.convertTo(f, CV_32F);
  f += noise;
  cv::Mat out;
  f.convertTo(out, CV_8U);
  return out;
}

}  // namespace dvslam::vision::testing
