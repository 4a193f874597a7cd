#pragma once
/// Merging two saved maps (issue 20: `dvslam-map merge`): B is registered into A's frame and the two
/// become one map.
///
/// Registration (align = auto): every landmark of B is matched by descriptor against A's (exact L2,
/// ratio test); the planar rigid transform T_A_B = (x, y, θ) is the RANSAC of 2-pair hypotheses over
/// those matches, scored by the pairs whose 3D points agree within χ²(3) 99 % of their summed
/// covariances (z must agree too: both maps stand on the same floor), refined by weighted least
/// squares (2D Procrustes) on the inliers. Accepted with at least `min_inliers` inliers, else the merge
/// is refused ("no_overlap": the maps do not show the same place, or not enough of it). align = none:
/// the maps are in the same frame already (e.g. both sessions started at the same known pose).
///
/// Fusion: a B landmark that is an inlier of the registration is the same point as its A landmark —
/// fused (information-weighted mean and covariance), A's id kept, the observation counts added; every
/// other B landmark is added, transformed into A's frame (mean rotated and translated, covariance
/// rotated; inverse-depth landmarks converted to points first), with a new id when its id is taken in A.
#include <cstdint>
#include <string>

#include "dvslam/checkpoint/map_file.hpp"
#include "dvslam/core/error.hpp"
#include "dvslam/core/pose2.hpp"

namespace dvslam::localization {

struct MergeOptions {
  enum class Align { kAuto, kNone };
  Align align{Align::kAuto};
  std::size_t min_inliers{12};
  double match_ratio{0.8};
  double gate_chi2{11.34};  ///< χ²(3) 99 %
  int ransac_iterations{2000};
  std::uint64_t seed{1};
};

struct MergeReport {
  core::Pose2 T_A_B;             ///< B's frame in A's
  std::size_t a_landmarks{0}, b_landmarks{0};
  std::size_t matches{0}, inliers{0};
  double inlier_rmse_m{0};       ///< of the registered inlier pairs (3D)
  std::size_t fused{0}, added{0}, renumbered{0};
};

/// Errors: "invalid" (a map that does not validate), "no_overlap" (registration failed; the figures in
/// the detail).
core::Result<checkpoint::SlamMap> merge_maps(const checkpoint::SlamMap& a, const checkpoint::SlamMap& b, const MergeOptions& options,
                                              MergeReport* report = nullptr);

}  // namespace dvslam::localization
