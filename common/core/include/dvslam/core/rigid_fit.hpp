#pragma once
/// Rigid registration of two point sets (used by place verification and trajectory alignment).
#include <optional>
#include <vector>

#include "dvslam/core/se3.hpp"

namespace dvslam::core {

/// Rigid transform T minimizing Σ w_i ‖dst_i - T src_i‖² (Umeyama 1991 without scale; reflection-safe).
/// nullopt for fewer than 3 points or a degenerate (collinear) set.
std::optional<Isometry3> fit_rigid(const std::vector<Eigen::Vector3d>& src, const std::vector<Eigen::Vector3d>& dst,
                                   const std::vector<double>& weights = {});

}  // namespace dvslam::core
