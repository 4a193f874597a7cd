// Rigid registration of point sets (Umeyama 1991 without scale).
#include "dvslam/core/rigid_fit.hpp"

#include <Eigen/SVD>
#include <algorithm>

namespace dvslam::core {

std::optional<Isometry3> fit_rigid(const std::vector<Eigen::Vector3d>& src, const std::vector<Eigen::Vector3d>& dst,
                                   const std::vector<double>& weights) {
  const std::size_t n = src.size();
  if (n < 3 || dst.size() != n || (!weights.empty() && weights.size() != n)) return std::nullopt;
  double W = 0;
  Eigen::Vector3d ms = Eigen::Vector3d::Zero(), md = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    const double w = weights.empty() ? 1.0 : weights[i];
    W += w;
    ms += w * src[i];
    md += w * dst[i];
  }
  if (!(W > 0)) return std::nullopt;
  ms /= W;
  md /= W;
  Eigen::Matrix3d S = Eigen::Matrix3d::Zero();
  double spread = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double w = weights.empty() ? 1.0 : weights[i];
    S += w * (dst[i] - md) * (src[i] - ms).transpose();
    spread += w * (src[i] - ms).squaredNorm();
  }
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(S, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Vector3d sv = svd.singularValues();
  // Collinear (or coincident) points: the second singular value vanishes relative to the spread.
  if (!(spread > 0) || sv(1) <= 1e-9 * std::max(1.0, sv(0))) return std::nullopt;
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  if ((svd.matrixU() * svd.matrixV().transpose()).determinant() < 0) D(2, 2) = -1;  // no reflections
  Isometry3 T = Isometry3::Identity();
  T.linear() = svd.matrixU() * D * svd.matrixV().transpose();
  T.translation() = md - T.linear() * ms;
  if (!T.matrix().allFinite()) return std::nullopt;
  return T;
}

}  // namespace dvslam::core
