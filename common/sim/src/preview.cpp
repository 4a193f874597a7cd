#include "dvslam/sim/preview.hpp"

#include <cmath>
#include <numbers>
#include <opencv2/imgproc.hpp>
#include <string>

namespace dvslam::sim {

cv::Mat render_preview(const World& world, const PreviewOptions& opt) {
  const Bounds2 b = world.bounds();
  const double s = opt.pixels_per_metre;
  const int W = static_cast<int>(std::ceil((b.max.x() - b.min.x()) * s)) + 2 * opt.margin_px;
  const int H = static_cast<int>(std::ceil((b.max.y() - b.min.y()) * s)) + 2 * opt.margin_px + 24;
  cv::Mat img(H, W, CV_8UC3, cv::Scalar(255, 255, 255));
  auto to_px = [&](const Eigen::Vector2d& p) {
    return cv::Point(static_cast<int>(std::lround((p.x() - b.min.x()) * s)) + opt.margin_px,
                     H - 24 - opt.margin_px - static_cast<int>(std::lround((p.y() - b.min.y()) * s)));
  };
  // Floor.
  cv::rectangle(img, to_px(b.min), to_px(b.max), cv::Scalar(235, 235, 235), cv::FILLED);
  // 1 m grid.
  for (double x = std::ceil(b.min.x()); x <= b.max.x(); x += 1.0)
    cv::line(img, to_px({x, b.min.y()}), to_px({x, b.max.y()}), cv::Scalar(215, 215, 215), 1);
  for (double y = std::ceil(b.min.y()); y <= b.max.y(); y += 1.0)
    cv::line(img, to_px({b.min.x(), y}), to_px({b.max.x(), y}), cv::Scalar(215, 215, 215), 1);
  // Walls and pillars (their footprints).
  for (const auto& [a, c] : world.wall_segments()) cv::line(img, to_px(a), to_px(c), cv::Scalar(40, 40, 40), 3, cv::LINE_AA);
  // Posters: coloured bars on their walls.
  for (const Poster& p : world.posters()) {
    const cv::Scalar col = p.style == "dot" ? cv::Scalar(0, 0, 255) : cv::Scalar(0, 140, 255);
    cv::line(img, to_px(p.corners_W[0].head<2>()), to_px(p.corners_W[1].head<2>()), col, 5, cv::LINE_AA);
  }
  if (opt.landmarks) {
    for (const WorldLandmark& l : world.landmarks()) {
      const cv::Scalar col = l.kind == "edge" ? cv::Scalar(160, 60, 160) : cv::Scalar(0, 90, 200);
      cv::circle(img, to_px(l.position_W.head<2>()), 2, col, cv::FILLED, cv::LINE_AA);
    }
  }
  if (opt.objects && world.moving_objects_enabled()) {
    for (const MovingObject& o : world.moving_objects()) {
      for (std::size_t i = 0; i + 1 < o.path.size(); ++i)
        cv::line(img, to_px(o.path[i]), to_px(o.path[i + 1]), cv::Scalar(60, 170, 60), 2, cv::LINE_AA);
      if (o.closed && o.path.size() > 2) cv::line(img, to_px(o.path.back()), to_px(o.path.front()), cv::Scalar(60, 170, 60), 2, cv::LINE_AA);
      const core::Pose2 p0 = o.pose(0);
      const int r = std::max(3, static_cast<int>(0.5 * std::max(o.size.x(), o.size.y()) * s));
      if (o.shape == "box") {
        const double c = std::cos(p0.theta), sn = std::sin(p0.theta), hx = 0.5 * o.size.x(), hy = 0.5 * o.size.y();
        std::vector<cv::Point> pts;
        for (const auto& q : {Eigen::Vector2d(-hx, -hy), Eigen::Vector2d(hx, -hy), Eigen::Vector2d(hx, hy), Eigen::Vector2d(-hx, hy)})
          pts.push_back(to_px({p0.x + c * q.x() - sn * q.y(), p0.y + sn * q.x() + c * q.y()}));
        cv::fillConvexPoly(img, pts, cv::Scalar(60, 170, 60), cv::LINE_AA);
      } else {
        cv::circle(img, to_px({p0.x, p0.y}), r, cv::Scalar(60, 170, 60), cv::FILLED, cv::LINE_AA);
      }
      cv::putText(img, o.name, to_px({p0.x, p0.y}) + cv::Point(r + 2, -r), cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(30, 110, 30), 1,
                  cv::LINE_AA);
    }
  }
  if (opt.route) {
    const Trajectory& tr = world.trajectory();
    const auto pts = tr.polyline(0.05);
    std::vector<cv::Point> poly;
    for (const auto& p : pts) poly.push_back(to_px(p));
    cv::polylines(img, poly, true, cv::Scalar(200, 80, 0), 2, cv::LINE_AA);
    // Direction arrows every 4 m and the start.
    for (double d = 0; d < tr.lap_length(); d += 4.0) {
      const double dd = d + tr.options().start_offset;
      const Eigen::Vector2d p = tr.point_at(dd);
      const double h = tr.heading_at(dd);
      cv::arrowedLine(img, to_px(p), to_px(p + 0.6 * Eigen::Vector2d(std::cos(h), std::sin(h))), cv::Scalar(200, 80, 0), 2,
                      cv::LINE_AA, 0, 0.4);
    }
    const core::Pose2 start = tr.pose(0);
    cv::circle(img, to_px({start.x, start.y}), 6, cv::Scalar(0, 0, 200), 2, cv::LINE_AA);
  }
  char caption[256];
  std::snprintf(caption, sizeof caption, "%s: %.0f x %.0f m, lap %.1f m (%.0f s), %d laps, %zu posters, %zu landmarks",
                world.name().c_str(), b.max.x() - b.min.x(), b.max.y() - b.min.y(), world.trajectory().lap_length(),
                world.trajectory().lap_duration_s(), world.trajectory().laps(), world.posters().size(), world.landmarks().size());
  cv::putText(img, caption, cv::Point(8, H - 8), cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  return img;
}

}  // namespace dvslam::sim
