#include "dvslam/eval/trajectory_metrics.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "dvslam/core/rigid_fit.hpp"

namespace dvslam::eval {

TrajectoryMetrics trajectory_metrics(const std::vector<core::Isometry3>& gt, const std::vector<core::Isometry3>& est,
                                     const TrajectoryMetricsOptions& opt) {
  if (gt.size() != est.size() || gt.size() < 2)
    throw std::invalid_argument("trajectory_metrics: need two trajectories of the same length >= 2");
  TrajectoryMetrics m;
  const std::size_t n = gt.size();
  m.distance_m.assign(n, 0.0);
  for (std::size_t i = 1; i < n; ++i)
    m.distance_m[i] = m.distance_m[i - 1] + (gt[i].translation() - gt[i - 1].translation()).norm();
  m.path_length_m = m.distance_m.back();
  std::vector<Eigen::Vector3d> pg, pe;
  double se = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double e = (est[i].translation() - gt[i].translation()).norm();
    m.error_m.push_back(e);
    se += e * e;
    pg.push_back(gt[i].translation());
    pe.push_back(est[i].translation());
  }
  m.ate_rmse_m = std::sqrt(se / static_cast<double>(n));
  const auto T = core::fit_rigid(pe, pg);
  if (T) {
    double sa = 0;
    for (std::size_t i = 0; i < n; ++i) sa += ((*T) * pe[i] - pg[i]).squaredNorm();
    m.ate_se3_rmse_m = std::sqrt(sa / static_cast<double>(n));
  } else {
    // Collinear positions (a straight drive): the rotation about the line is free; align the centroids.
    Eigen::Vector3d mg = Eigen::Vector3d::Zero(), me = Eigen::Vector3d::Zero();
    for (std::size_t i = 0; i < n; ++i) {
      mg += pg[i] / static_cast<double>(n);
      me += pe[i] / static_cast<double>(n);
    }
    double sa = 0;
    for (std::size_t i = 0; i < n; ++i) sa += (pe[i] - me - (pg[i] - mg)).squaredNorm();
    m.ate_se3_rmse_m = std::sqrt(sa / static_cast<double>(n));
  }
  m.final_err_m = m.error_m.back();
  m.final_err_pct = m.path_length_m > 0 ? 100.0 * m.final_err_m / m.path_length_m : 0.0;
  double st = 0, sr = 0;
  const std::size_t step = static_cast<std::size_t>(std::max(1, opt.step));
  for (std::size_t i = 0; i < n; i += step) {
    for (double len : opt.lengths) {
      // The first frame j whose path length from i reaches len (devkit: lastFrameFromSegmentLength).
      std::size_t j = i;
      while (j < n && m.distance_m[j] - m.distance_m[i] < len) ++j;
      if (j >= n) continue;
      const core::Isometry3 dg = gt[i].inverse() * gt[j];
      const core::Isometry3 de = est[i].inverse() * est[j];
      const core::Isometry3 E = de.inverse() * dg;
      const double c = std::clamp(0.5 * (E.linear().trace() - 1.0), -1.0, 1.0);
      st += E.translation().norm() / len;
      sr += std::acos(c) / len;
      ++m.rpe_segments;
    }
  }
  if (m.rpe_segments > 0) {
    m.rpe_trans_pct = 100.0 * st / m.rpe_segments;
    m.rpe_rot_deg_m = sr / m.rpe_segments * 180.0 / M_PI;
  }
  return m;
}

}  // namespace dvslam::eval
