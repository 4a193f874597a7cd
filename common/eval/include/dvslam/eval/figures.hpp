#pragma once
/// The standard outputs of a filter comparison: trajectory CSV and the paper's figures (Fig. 4
/// trajectories + landmarks, Figs. 5-6 RMSE over time, Figs. 7-8 a posteriori errors and diag Ψ, and
/// the ANEES over time against its χ² interval). Reusable by every tool that runs filters on a
/// Sequence (dvslam-sim, the vision pipeline on the synthetic image world, ...).
#include <string>
#include <vector>

#include "dvslam/core/error.hpp"
#include "dvslam/eval/metrics.hpp"
#include "dvslam/eval/plot.hpp"
#include "dvslam/eval/report.hpp"

namespace dvslam::eval {

/// A filter's Monte-Carlo result for the over-time figures.
struct FilterMonteCarlo {
  std::string filter;
  MonteCarlo::OverTime over_time;
  FilterSummary summary;
};

/// The colour used for a filter name everywhere (truth black, odometry red, ekf blue, ...).
cv::Scalar filter_color(const std::string& filter);

/// t_s, truth x/y/θ (empty where there is no truth), then per filter x, y, θ and the standard deviations
/// σx, σy, σθ, one row per recorded step of the first run (every `stride`-th).
core::Status write_trajectory_csv(const std::string& path, const estimation::Sequence& seq, const std::vector<FilterRun>& runs,
                                  int stride = 1);
/// Fig. 4: ground truth, each filter's path, true landmarks (black ×) and each SLAM filter's final map.
core::Status plot_trajectories(const std::string& path, const estimation::Sequence& seq, const std::vector<FilterRun>& runs,
                               const std::string& title);
/// Figs. 5-6: RMSE across runs over time of x, y, θ, position and the map.
core::Status plot_rmse_over_time(const std::string& path, const std::vector<FilterMonteCarlo>& filters, const std::string& title);
/// ANEES over time (log scale) with the 95 % χ² interval of the number of runs.
core::Status plot_nees(const std::string& path, const std::vector<FilterMonteCarlo>& filters, const std::string& title);
/// Figs. 7-8: diag Ψ of ASVSF over time and the a posteriori errors ‖ē‖ of SVSF and ASVSF (run 0).
core::Status plot_psi(const std::string& path, const estimation::Sequence& seq, const std::vector<FilterRun>& runs,
                      const std::string& title);

/// One estimator's pose error over time with its believed standard deviations (for error_envelope).
struct ErrorEnvelope {
  std::string name;
  std::vector<double> t_s, ex, ey, etheta;  ///< estimate − truth (m, m, rad wrapped)
  std::vector<double> sx, sy, stheta;       ///< √ of the covariance diagonal (m, m, rad)
};
/// Whether a filter's covariance is believable: per estimator (one row) and component (x, y, θ) the
/// error with the ±3σ envelope the filter reports around zero; a consistent filter's error stays
/// inside it (99.7 % of the time per component, if Gaussian).
core::Status plot_error_envelopes(const std::string& path, const std::vector<ErrorEnvelope>& estimators, const std::string& title);
/// The same panels, for a caller that composes its own figure.
std::vector<Axes> error_envelope_panels(const ErrorEnvelope& e, cv::Scalar color);

}  // namespace dvslam::eval
