#include "dvslam/eval/plot.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace dvslam::eval {
namespace {

constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;

std::string tick_label(double v, double step) {
  char buf[32];
  if (v != 0.0 && (std::abs(v) >= 1e5 || std::abs(v) < 1e-3)) {
    std::snprintf(buf, sizeof buf, "%.0e", v);
  } else {
    const int decimals = std::max(0, static_cast<int>(std::ceil(-std::log10(step) - 1e-9)));
    std::snprintf(buf, sizeof buf, "%.*f", std::min(decimals, 6), v);
  }
  return buf;
}

void dashed_line(cv::Mat& img, cv::Point a, cv::Point b, const cv::Scalar& c, int thickness) {
  const double len = std::hypot(b.x - a.x, b.y - a.y);
  const int n = std::max(1, static_cast<int>(len / 8));
  for (int i = 0; i < n; i += 2) {
    const double s0 = static_cast<double>(i) / n, s1 = std::min(1.0, static_cast<double>(i + 1) / n);
    cv::line(img, cv::Point(static_cast<int>(a.x + s0 * (b.x - a.x)), static_cast<int>(a.y + s0 * (b.y - a.y))),
             cv::Point(static_cast<int>(a.x + s1 * (b.x - a.x)), static_cast<int>(a.y + s1 * (b.y - a.y))), c, thickness, cv::LINE_AA);
  }
}

}  // namespace

cv::Scalar palette(int i) {
  static const cv::Scalar kColors[] = {
      {40, 40, 220},   // red
      {200, 120, 30},  // blue
      {40, 160, 40},   // green
      {180, 60, 160},  // purple
      {20, 150, 230},  // orange
      {150, 150, 20},  // teal
      {90, 90, 90},    // grey
      {60, 200, 200},  // yellow
  };
  const int n = static_cast<int>(sizeof kColors / sizeof kColors[0]);
  return kColors[((i % n) + n) % n];
}

std::vector<double> nice_ticks(double lo, double hi, int target) {
  std::vector<double> t;
  if (!(hi > lo) || !std::isfinite(lo) || !std::isfinite(hi)) return t;
  const double raw = (hi - lo) / std::max(1, target);
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  double step = mag;
  for (double m : {1.0, 2.0, 5.0, 10.0}) {
    step = m * mag;
    if (step >= raw) break;
  }
  for (double v = std::ceil(lo / step) * step; v <= hi + 1e-9 * step; v += step) t.push_back(std::abs(v) < 1e-12 * step ? 0.0 : v);
  return t;
}

namespace {

const cv::Scalar kGridColor(225, 225, 225), kForeground(40, 40, 40);

/// The plot area and the data range it shows (y in decades when the axes are log_y).
struct PlotFrame {
  cv::Rect plot;
  bool log_y{false};
  double x0{0}, x1{1}, y0{0}, y1{1};

  double ty(double y) const { return log_y ? (y > 0 ? std::log10(y) : std::numeric_limits<double>::quiet_NaN()) : y; }
  double px(double x) const { return plot.x + (x - x0) / (x1 - x0) * plot.width; }
  double py(double y) const { return plot.y + plot.height - (y - y0) / (y1 - y0) * plot.height; }
  cv::Point pt(double x, double y) const {
    return cv::Point(static_cast<int>(std::lround(px(x))), static_cast<int>(std::lround(py(y))));
  }
};

/// Sets the frame's range: the finite data and reference lines (or the axes' limits), padded.
void fit_range(PlotFrame& f, const Axes& ax) {
  const cv::Rect& plot = f.plot;
  // Data range.
  double x0 = std::numeric_limits<double>::infinity(), x1 = -x0, y0 = x0, y1 = -x0;
  for (const auto& s : ax.series)
    for (std::size_t i = 0; i < std::min(s.x.size(), s.y.size()); ++i) {
      const double yy = f.ty(s.y[i]);
      if (!std::isfinite(s.x[i]) || !std::isfinite(yy)) continue;
      x0 = std::min(x0, s.x[i]), x1 = std::max(x1, s.x[i]), y0 = std::min(y0, yy), y1 = std::max(y1, yy);
    }
  for (const auto& h : ax.hlines) {
    const double yy = f.ty(h.y);
    if (std::isfinite(yy)) y0 = std::min(y0, yy), y1 = std::max(y1, yy);
  }
  if (!std::isfinite(x0)) x0 = 0, x1 = 1;
  if (!std::isfinite(y0)) y0 = 0, y1 = 1;
  if (ax.xlim) x0 = ax.xlim->first, x1 = ax.xlim->second;
  if (ax.ylim) y0 = f.ty(ax.ylim->first), y1 = f.ty(ax.ylim->second);
  if (x1 - x0 < 1e-12) x0 -= 0.5, x1 += 0.5;
  if (y1 - y0 < 1e-12) y0 -= 0.5, y1 += 0.5;
  if (!ax.ylim) {
    const double pad = 0.05 * (y1 - y0);
    y0 -= pad, y1 += pad;
  }
  if (!ax.xlim && ax.equal_aspect) {
    const double pad = 0.03 * (x1 - x0);
    x0 -= pad, x1 += pad;
  }
  if (ax.equal_aspect) {
    // Same metres per pixel on both axes: widen the smaller range.
    const double sx = (x1 - x0) / plot.width, sy = (y1 - y0) / plot.height;
    if (sx > sy) {
      const double c = 0.5 * (y0 + y1), h = 0.5 * sx * plot.height;
      y0 = c - h, y1 = c + h;
    } else {
      const double c = 0.5 * (x0 + x1), h = 0.5 * sy * plot.width;
      x0 = c - h, x1 = c + h;
    }
  }
  f.x0 = x0, f.x1 = x1, f.y0 = y0, f.y1 = y1;
}

void draw_x_ticks(cv::Mat& img, const PlotFrame& f) {
  const cv::Rect& plot = f.plot;
  const auto xt = nice_ticks(f.x0, f.x1, std::max(3, plot.width / 90));
  for (double v : xt) {
    const int X = static_cast<int>(std::lround(f.px(v)));
    cv::line(img, {X, plot.y}, {X, plot.y + plot.height}, kGridColor, 1);
    const std::string s = tick_label(v, xt.size() > 1 ? xt[1] - xt[0] : 1.0);
    int base = 0;
    const auto ts = cv::getTextSize(s, kFont, 0.4, 1, &base);
    cv::putText(img, s, {X - ts.width / 2, plot.y + plot.height + 16}, kFont, 0.4, kForeground, 1, cv::LINE_AA);
  }
}

std::vector<double> y_ticks(const PlotFrame& f) {
  const double y0 = f.y0, y1 = f.y1;
  std::vector<double> yt;
  if (f.log_y) {
    // Decades, plus 2 and 5 × 10^k when fewer than three decades are shown.
    const bool fine = y1 - y0 < 3.0;
    for (double e = std::floor(y0); e <= std::ceil(y1); e += 1.0)
      for (double m : {1.0, 2.0, 5.0}) {
        if (m != 1.0 && !fine) continue;
        const double v = e + std::log10(m);
        if (v >= y0 - 1e-9 && v <= y1 + 1e-9) yt.push_back(v);
      }
    if (yt.size() < 3) {
      // Less than a decade: linear "nice" ticks of the values, placed on the log axis.
      yt.clear();
      for (double v : nice_ticks(std::pow(10.0, y0), std::pow(10.0, y1), 5))
        if (v > 0) yt.push_back(std::log10(v));
    }
  } else {
    yt = nice_ticks(y0, y1, std::max(3, f.plot.height / 50));
  }
  return yt;
}

void draw_y_ticks(cv::Mat& img, const PlotFrame& f) {
  const cv::Rect& plot = f.plot;
  const std::vector<double> yt = y_ticks(f);
  for (double v : yt) {
    const int Y = static_cast<int>(std::lround(f.py(v)));
    cv::line(img, {plot.x, Y}, {plot.x + plot.width, Y}, kGridColor, 1);
    std::string s;
    if (f.log_y) {
      char buf[32];
      std::snprintf(buf, sizeof buf, "%.3g", std::pow(10.0, v));
      s = buf;
    } else {
      s = tick_label(v, yt.size() > 1 ? yt[1] - yt[0] : 1.0);
    }
    int base = 0;
    const auto ts = cv::getTextSize(s, kFont, 0.4, 1, &base);
    cv::putText(img, s, {plot.x - ts.width - 5, Y + 4}, kFont, 0.4, kForeground, 1, cv::LINE_AA);
  }
}

// Reference lines, then the series, clipped to the plot area.
void draw_data(cv::Mat& img, const Axes& ax, const PlotFrame& f) {
  cv::Mat roi = img(f.plot);
  const cv::Point off(-f.plot.x, -f.plot.y);
  for (const auto& h : ax.hlines) {
    const double yy = f.ty(h.y);
    if (!std::isfinite(yy)) continue;
    const cv::Point a = f.pt(f.x0, yy) + off, b = f.pt(f.x1, yy) + off;
    if (h.dashed) dashed_line(roi, a, b, h.color, 1);
    else cv::line(roi, a, b, h.color, 1, cv::LINE_AA);
  }
  for (const auto& s : ax.series) {
    const std::size_t n = std::min(s.x.size(), s.y.size());
    const bool line = s.style != Series::Style::kMarkers, markers = s.style != Series::Style::kLine;
    std::vector<cv::Point> poly;
    auto flush = [&] {
      if (poly.size() >= 2) cv::polylines(roi, poly, false, s.color, s.thickness, cv::LINE_AA);
      poly.clear();
    };
    for (std::size_t i = 0; i < n; ++i) {
      const double yy = f.ty(s.y[i]);
      if (!std::isfinite(s.x[i]) || !std::isfinite(yy)) {
        flush();
        continue;
      }
      const cv::Point p = f.pt(s.x[i], yy) + off;
      if (line) {
        if (poly.empty() || poly.back() != p) poly.push_back(p);
      }
      if (markers) cv::drawMarker(roi, p, s.color, s.marker, s.marker_size, std::max(1, s.thickness), cv::LINE_AA);
    }
    flush();
  }
}

/// The title, the x label and the y label (rotated), around the plot area.
void draw_labels(cv::Mat& img, const Axes& ax, const cv::Rect& plot, cv::Size size) {
  cv::putText(img, ax.title, {plot.x, 20}, kFont, 0.5, kForeground, 1, cv::LINE_AA);
  if (!ax.xlabel.empty()) {
    int base = 0;
    const auto ts = cv::getTextSize(ax.xlabel, kFont, 0.45, 1, &base);
    cv::putText(img, ax.xlabel, {plot.x + (plot.width - ts.width) / 2, size.height - 8}, kFont, 0.45, kForeground, 1,
                cv::LINE_AA);
  }
  if (!ax.ylabel.empty()) {
    // Rotated text: draw into a strip and rotate it.
    int base = 0;
    const auto ts = cv::getTextSize(ax.ylabel, kFont, 0.45, 1, &base);
    cv::Mat strip(ts.height + base + 4, ts.width + 4, CV_8UC3, cv::Scalar(255, 255, 255));
    cv::putText(strip, ax.ylabel, {2, ts.height + 1}, kFont, 0.45, kForeground, 1, cv::LINE_AA);
    cv::Mat rot;
    cv::rotate(strip, rot, cv::ROTATE_90_COUNTERCLOCKWISE);
    const int yy = std::max(0, plot.y + (plot.height - rot.rows) / 2);
    if (rot.rows <= size.height - yy && rot.cols + 2 <= size.width) rot.copyTo(img(cv::Rect(2, yy, rot.cols, rot.rows)));
  }
}

/// A legend row for every labelled series and reference line.
void draw_legend(cv::Mat& img, const Axes& ax, const PlotFrame& f) {
  const cv::Rect& plot = f.plot;
  int lw = 0, rows = 0;
  for (const auto& s : ax.series)
    if (!s.label.empty()) {
      int base = 0;
      lw = std::max(lw, cv::getTextSize(s.label, kFont, 0.4, 1, &base).width);
      ++rows;
    }
  for (const auto& h : ax.hlines)
    if (!h.label.empty()) {
      int base = 0;
      lw = std::max(lw, cv::getTextSize(h.label, kFont, 0.4, 1, &base).width);
      ++rows;
    }
  // The legend goes into the plot corner that hides the fewest data points.
  const int box_w = lw + 42, box_h = 15 * rows + 4;
  const cv::Rect corners[] = {{plot.x + plot.width - box_w - 4, plot.y + 2, box_w, box_h},
                              {plot.x + 4, plot.y + 2, box_w, box_h},
                              {plot.x + plot.width - box_w - 4, plot.y + plot.height - box_h - 2, box_w, box_h},
                              {plot.x + 4, plot.y + plot.height - box_h - 2, box_w, box_h}};
  int best = 0;
  long best_hits = -1;
  for (int c = 0; c < 4; ++c) {
    long hits = 0;
    for (const auto& s : ax.series)
      for (std::size_t i = 0; i < std::min(s.x.size(), s.y.size()); ++i) {
        const double yy = f.ty(s.y[i]);
        if (std::isfinite(s.x[i]) && std::isfinite(yy) && corners[c].contains(f.pt(s.x[i], yy))) ++hits;
      }
    if (best_hits < 0 || hits < best_hits) best = c, best_hits = hits;
  }
  const int lx = corners[best].x + 4;
  int ly = corners[best].y + 8;
  if (rows > 0) cv::rectangle(img, corners[best], cv::Scalar(255, 255, 255), cv::FILLED);
  auto legend_row = [&](const std::string& text, const cv::Scalar& c, bool marker, int mk, bool dashed) {
    if (marker) cv::drawMarker(img, {lx + 12, ly + 1}, c, mk, 7, 1, cv::LINE_AA);
    else if (dashed) dashed_line(img, {lx, ly + 1}, {lx + 24, ly + 1}, c, 1);
    else cv::line(img, {lx, ly + 1}, {lx + 24, ly + 1}, c, 2, cv::LINE_AA);
    cv::putText(img, text, {lx + 30, ly + 5}, kFont, 0.4, kForeground, 1, cv::LINE_AA);
    ly += 15;
  };
  for (const auto& s : ax.series)
    if (!s.label.empty()) legend_row(s.label, s.color, s.style == Series::Style::kMarkers, s.marker, false);
  for (const auto& h : ax.hlines)
    if (!h.label.empty()) legend_row(h.label, h.color, false, 0, h.dashed);
}

}  // namespace

cv::Mat render_axes(const Axes& ax, cv::Size size) {
  cv::Mat img(size, CV_8UC3, cv::Scalar(255, 255, 255));
  const int left = 70, right = 15, top = 30, bottom = 45;
  PlotFrame f;
  f.plot = cv::Rect(left, top, std::max(10, size.width - left - right), std::max(10, size.height - top - bottom));
  f.log_y = ax.log_y;
  fit_range(f, ax);

  // Grid and ticks.
  draw_x_ticks(img, f);
  draw_y_ticks(img, f);
  cv::rectangle(img, f.plot, kForeground, 1);

  draw_data(img, ax, f);

  // Labels, title, legend.
  draw_labels(img, ax, f.plot, size);
  draw_legend(img, ax, f);
  return img;
}

cv::Mat render_grid(const std::vector<Axes>& panels, int cols, cv::Size panel, const std::string& title) {
  cols = std::max(1, cols);
  const int rows = static_cast<int>((panels.size() + static_cast<std::size_t>(cols) - 1) / static_cast<std::size_t>(cols));
  const int head = title.empty() ? 0 : 30;
  cv::Mat img(std::max(1, rows) * panel.height + head, cols * panel.width, CV_8UC3, cv::Scalar(255, 255, 255));
  if (!title.empty()) cv::putText(img, title, {10, 21}, kFont, 0.6, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  for (std::size_t i = 0; i < panels.size(); ++i) {
    const int r = static_cast<int>(i) / cols, c = static_cast<int>(i) % cols;
    render_axes(panels[i], panel).copyTo(img(cv::Rect(c * panel.width, head + r * panel.height, panel.width, panel.height)));
  }
  return img;
}

core::Status save_png(const std::string& path, const cv::Mat& image) {
  try {
    if (!cv::imwrite(path, image)) return core::make_error("io", "cannot write '" + path + "'");
  } catch (const cv::Exception& e) {
    return core::make_error("io", "cannot write '" + path + "': " + e.what());
  }
  return core::Ok{};
}

}  // namespace dvslam::eval
