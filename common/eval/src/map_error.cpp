#include "dvslam/eval/map_error.hpp"

#include <cmath>

#include "dvslam/estimation/inverse_depth_model.hpp"

namespace dvslam::eval {
namespace {

/// The squared error of one estimate against its true point, or nullopt when `points` leaves it out.
std::optional<double> squared_error(const estimation::LandmarkEstimate& e, const Eigen::Vector3d& p_W,
                                    MapPoints points) {
  using estimation::LandmarkKind;
  if (points == MapPoints::kXyz) {
    const auto p = estimation::landmark_xyz(e);
    if (!p) return std::nullopt;
    return (*p - p_W).squaredNorm();
  }
  if (e.kind == LandmarkKind::kPoint2 && e.mean.size() == 2) return (e.mean - p_W.head<2>()).squaredNorm();
  if (e.kind == LandmarkKind::kPoint3 && e.mean.size() == 3) return (e.mean - p_W).squaredNorm();
  return std::nullopt;  // inverse depth: not a point yet
}

/// Sums the squared errors in the order they are added.
struct Accumulator {
  explicit Accumulator(MapPoints p) : points(p) {}
  MapPoints points;
  double sum{0.0};
  MapError out;
  void add(const estimation::LandmarkEstimate& e, const Eigen::Vector3d& p_W) {
    const auto e2 = squared_error(e, p_W, points);
    if (!e2) return;
    sum += *e2;
    ++out.matched;
  }
  MapError finish() {
    if (out.matched > 0) out.rmse = std::sqrt(sum / out.matched);
    return out;
  }
};

}  // namespace

MapError map_error(const estimation::SlamFilter& filter, const std::vector<estimation::TruthLandmark>& truth,
                   MapPoints points) {
  Accumulator acc(points);
  for (const auto& t : truth)
    if (const auto est = filter.landmark(t.id)) acc.add(*est, t.position);
  return acc.finish();
}

MapError map_error(const std::vector<estimation::LandmarkEstimate>& estimates, const MapTruthLookup& truth,
                   MapPoints points) {
  Accumulator acc(points);
  for (const auto& e : estimates) {
    const auto t = truth(e.id);
    if (!t) continue;
    if (t->on_moving_object) {
      ++acc.out.on_moving_objects;
      continue;
    }
    acc.add(e, t->p_W);
  }
  return acc.finish();
}

double map_rmse(const estimation::SlamFilter& filter, const std::vector<estimation::TruthLandmark>& truth,
                int* matched) {
  const MapError e = map_error(filter, truth);
  if (matched) *matched = e.matched;
  return e.rmse;
}

}  // namespace dvslam::eval
