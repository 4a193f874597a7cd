#pragma once
/// The map error: RMS landmark position error (m) of a filter's map against the true landmarks, matched
/// by id. The one implementation behind run_sequence's RunStep::map_rmse (the simulations, MRCLAM) and the
/// offline runner's map error (rendered worlds).
///
/// Which estimates are compared, and how (MapPoints):
///   kAsEstimated — kPoint2 landmarks in x, y; kPoint3 landmarks in x, y, z; inverse-depth landmarks are
///                  left out (not a point yet). run_sequence's figures.
///   kXyz         — every landmark through estimation::landmark_xyz, in x, y, z: kPoint3 as is, inverse
///                  depth converted to its point (left out when ρ ≤ 1e-6), kPoint2 left out (no z).
///                  The offline runner's figures.
/// Landmarks without truth are left out. `matched` counts the compared ones; the error is NaN when none.
#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <limits>
#include <optional>
#include <vector>

#include "dvslam/estimation/filter.hpp"
#include "dvslam/estimation/sequence.hpp"

namespace dvslam::eval {

enum class MapPoints { kAsEstimated, kXyz };

struct MapError {
  double rmse{std::numeric_limits<double>::quiet_NaN()};  ///< m; NaN when nothing was compared
  int matched{0};                                         ///< landmarks compared
  std::size_t on_moving_objects{0};                       ///< estimates whose truth is on a moving object (left out)
};

/// The true point of one landmark, as a truth lookup answers it.
struct MapTruthPoint {
  Eigen::Vector3d p_W{Eigen::Vector3d::Zero()};  ///< m, in W
  bool on_moving_object{false};                  ///< such landmarks are counted and left out
};
/// The truth of a landmark id, or nullopt when it has none.
using MapTruthLookup = std::function<std::optional<MapTruthPoint>(std::uint64_t id)>;

/// By truth: for each of `truth` in order, the filter's estimate of that id (SlamFilter::landmark: one read
/// per true landmark, no whole-map recovery). This is what run_sequence evaluates.
MapError map_error(const estimation::SlamFilter& filter, const std::vector<estimation::TruthLandmark>& truth,
                   MapPoints points = MapPoints::kAsEstimated);

/// By estimate: each of `estimates` (e.g. SlamFilter::landmarks()) in order, looked up in `truth`; estimates
/// whose truth is on a moving object are counted in MapError::on_moving_objects and left out.
MapError map_error(const std::vector<estimation::LandmarkEstimate>& estimates, const MapTruthLookup& truth,
                   MapPoints points);

/// map_error(filter, truth, kAsEstimated): the RMS error, and the number compared in `matched`.
double map_rmse(const estimation::SlamFilter& filter, const std::vector<estimation::TruthLandmark>& truth,
                int* matched = nullptr);

}  // namespace dvslam::eval
