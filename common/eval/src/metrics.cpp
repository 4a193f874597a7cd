#include "dvslam/eval/metrics.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>

#include "dvslam/core/stats.hpp"
#include "dvslam/estimation/chi2.hpp"
#include "dvslam/eval/run_sequence.hpp"

namespace dvslam::eval {
namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
}

double rms(const std::vector<double>& v) {
  double s = 0.0;
  std::size_t n = 0;
  for (double x : v) {
    if (!std::isfinite(x)) continue;
    s += x * x;
    ++n;
  }
  return n ? std::sqrt(s / static_cast<double>(n)) : kNaN;
}

double mean_finite(const std::vector<double>& v) {
  double s = 0.0;
  std::size_t n = 0;
  for (double x : v) {
    if (!std::isfinite(x)) continue;
    s += x;
    ++n;
  }
  return n ? s / static_cast<double>(n) : kNaN;
}

double stddev_finite(const std::vector<double>& v) {
  const double m = mean_finite(v);
  double s = 0.0;
  std::size_t n = 0;
  for (double x : v) {
    if (!std::isfinite(x)) continue;
    s += (x - m) * (x - m);
    ++n;
  }
  return n > 1 ? std::sqrt(s / static_cast<double>(n - 1)) : (n == 1 ? 0.0 : kNaN);
}

double pose_nees(const Eigen::Vector3d& e, const Eigen::Matrix3d& P) {
  Eigen::LLT<Eigen::Matrix3d> llt(0.5 * (P + P.transpose()));
  if (llt.info() != Eigen::Success) return kNaN;
  return e.dot(llt.solve(e));
}

Interval anees_interval(int dof, int runs, double prob) {
  const double k = static_cast<double>(dof) * runs;
  return {estimation::chi2_quantile(0.5 * (1.0 - prob), k) / runs, estimation::chi2_quantile(0.5 * (1.0 + prob), k) / runs};
}

std::optional<core::Pose2> interpolate_pose(const std::vector<estimation::StampedPose>& truth, core::TimeNs t, double max_gap_s) {
  if (truth.empty() || t < truth.front().t_ns || t > truth.back().t_ns) return std::nullopt;
  const auto it = std::lower_bound(truth.begin(), truth.end(), t,
                                   [](const estimation::StampedPose& p, core::TimeNs tt) { return p.t_ns < tt; });
  if (it->t_ns == t) return it->pose;
  const auto& b = *it;
  const auto& a = *(it - 1);
  if (core::to_seconds(b.t_ns - a.t_ns) > max_gap_s) return std::nullopt;
  const double s = static_cast<double>(t - a.t_ns) / static_cast<double>(b.t_ns - a.t_ns);
  return core::Pose2(a.pose.x + s * (b.pose.x - a.pose.x), a.pose.y + s * (b.pose.y - a.pose.y),
                     a.pose.theta + s * core::wrap_angle(b.pose.theta - a.pose.theta));
}

Se2Alignment align_se2(const std::vector<Eigen::Vector2d>& truth, const std::vector<Eigen::Vector2d>& est) {
  Se2Alignment out;
  const std::size_t n = std::min(truth.size(), est.size());
  if (n == 0) {
    out.rmse = kNaN;
    return out;
  }
  Eigen::Vector2d mt = Eigen::Vector2d::Zero(), me = Eigen::Vector2d::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    mt += truth[i];
    me += est[i];
  }
  mt /= static_cast<double>(n);
  me /= static_cast<double>(n);
  // Umeyama in 2D: the rotation angle maximizing Σ (t_i − t̄)ᵀ R (e_i − ē).
  double sc = 0.0, ss = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector2d a = est[i] - me, b = truth[i] - mt;
    sc += a.x() * b.x() + a.y() * b.y();
    ss += a.x() * b.y() - a.y() * b.x();
  }
  const double phi = (sc == 0.0 && ss == 0.0) ? 0.0 : std::atan2(ss, sc);
  const Eigen::Rotation2Dd R(phi);
  const Eigen::Vector2d tr = mt - R * me;
  out.T = core::Pose2(tr.x(), tr.y(), phi);
  double s = 0.0;
  for (std::size_t i = 0; i < n; ++i) s += (R * est[i] + tr - truth[i]).squaredNorm();
  out.rmse = std::sqrt(s / static_cast<double>(n));
  return out;
}

ErrorSeries error_series(const estimation::Sequence& seq, const estimation::RunResult& run, const ErrorOptions& opt) {
  ErrorSeries es;
  int eligible = 0;
  for (std::size_t k = 0; k < run.steps.size(); ++k) {
    const auto& st = run.steps[k];
    if (std::isfinite(st.map_rmse)) {
      es.map_t_s.push_back(core::to_seconds(st.t_ns - seq.t0_ns));
      es.map_rmse.push_back(st.map_rmse);
    }
    if (opt.frames_only && !st.had_frame) continue;
    const auto gt = interpolate_pose(seq.ground_truth, st.t_ns, opt.max_truth_gap_s);
    if (!gt) continue;
    if (eligible++ % std::max(1, opt.stride) != 0) continue;
    const Eigen::Vector3d e(st.pose.x - gt->x, st.pose.y - gt->y, core::wrap_angle(st.pose.theta - gt->theta));
    es.t_s.push_back(core::to_seconds(st.t_ns - seq.t0_ns));
    es.step.push_back(static_cast<int>(k));
    es.ex.push_back(e.x());
    es.ey.push_back(e.y());
    es.etheta.push_back(e.z());
    es.epos.push_back(std::hypot(e.x(), e.y()));
    es.nees.push_back(pose_nees(e, st.P));
    es.truth_xy.push_back(gt->translation());
    es.est_xy.push_back(st.pose.translation());
  }
  return es;
}

RunMetrics run_metrics(const estimation::Sequence& seq, const estimation::RunResult& run, const ErrorSeries& es) {
  RunMetrics m;
  m.rmse_x = rms(es.ex);
  m.rmse_y = rms(es.ey);
  m.rmse_theta = rms(es.etheta);
  m.rmse_position = rms(es.epos);
  m.samples = static_cast<int>(es.t_s.size());
  m.ate_position_rmse = align_se2(es.truth_xy, es.est_xy).rmse;
  m.mean_nees = mean_finite(es.nees);
  m.rmse_map = kNaN;
  if (!run.steps.empty()) {
    m.rmse_map = run.steps.back().map_rmse;
    m.map_landmarks = run.steps.back().map_matched;
  }
  std::vector<double> t_us;
  for (const auto& st : run.steps)
    if (st.had_frame) t_us.push_back(static_cast<double>(st.step_ns) * 1e-3);
  m.step_time_us_median = core::median(t_us);
  for (const auto& st : run.steps) {
    m.nis_sum += st.nis_sum;
    m.nis_updates += st.updates;
  }
  for (const auto& f : seq.frames)
    if (!f.observations.empty()) {
      m.z_dim = static_cast<int>(f.observations.front().z.size());
      break;
    }
  return m;
}

}  // namespace dvslam::eval

namespace dvslam::eval {

FilterRun run_and_evaluate(estimation::SlamFilter& filter, const estimation::Sequence& seq, const ErrorOptions& error_options,
                           const estimation::RunOptions& run_options) {
  FilterRun r;
  r.filter = filter.kind();
  r.result = run_sequence(filter, seq, run_options);
  r.errors = error_series(seq, r.result, error_options);
  r.metrics = run_metrics(seq, r.result, r.errors);
  return r;
}

}  // namespace dvslam::eval
