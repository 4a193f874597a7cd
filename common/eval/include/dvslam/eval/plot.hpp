#pragma once
/// Minimal line / scatter plots drawn with OpenCV (no other plotting dependency): axes with "nice"
/// ticks, optional log-y and equal aspect, a legend, horizontal reference lines, several panels on a
/// grid. Used for the paper's figures (trajectories, RMSE over time, Ψ, NEES) and reusable by any tool.
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "dvslam/core/error.hpp"

namespace dvslam::eval {

struct Series {
  enum class Style { kLine, kMarkers, kLineAndMarkers };
  std::string label;  ///< legend text (empty: not in the legend)
  std::vector<double> x, y;  ///< non-finite points break a line
  cv::Scalar color{0, 0, 0};
  int thickness{1};
  Style style{Style::kLine};
  int marker{cv::MARKER_CROSS};
  int marker_size{7};
};

struct HLine {
  double y{0.0};
  cv::Scalar color{120, 120, 120};
  std::string label;
  bool dashed{true};
};

struct Axes {
  std::string title, xlabel, ylabel;
  std::vector<Series> series;
  std::vector<HLine> hlines;
  bool log_y{false};
  bool equal_aspect{false};
  std::optional<std::pair<double, double>> xlim, ylim;
};

/// A distinct colour (BGR) for series i.
cv::Scalar palette(int i);

/// Renders one set of axes into an image of `size`.
cv::Mat render_axes(const Axes& axes, cv::Size size);
/// Renders panels on a grid of `cols` columns, each `panel` pixels, with an optional title on top.
cv::Mat render_grid(const std::vector<Axes>& panels, int cols, cv::Size panel, const std::string& title = "");
/// Writes a PNG; error when it cannot be written.
core::Status save_png(const std::string& path, const cv::Mat& image);

/// "Nice" tick positions covering [lo, hi] (about `target` ticks, steps 1, 2, 5 × 10^k).
std::vector<double> nice_ticks(double lo, double hi, int target = 6);

}  // namespace dvslam::eval
