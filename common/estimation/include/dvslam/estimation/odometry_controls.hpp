#pragma once
/// Odometry → controls (§2), the part of SlamPipeline that turns the odometry stream into the controls
/// of the filter's prediction. It holds the odometry samples received and not yet consumed, and the
/// cursor where the filter's prediction stands in them; it does not touch the filter: controls_to(t)
/// gives the control steps that take the prediction to t, which the pipeline applies in order.
///
/// A control is the difference of consecutive dead-reckoned poses: u = (Δx/T, Δθ/T) over
/// T = t_k − t_k−1 in the previous sample's frame. A lost sample therefore loses no motion — the next
/// one's difference contains it — and a frame is predicted exactly to its stamp by splitting the
/// odometry interval that contains it.
#include <cstdint>
#include <deque>
#include <optional>
#include <vector>

#include "dvslam/core/options.hpp"
#include "dvslam/core/messages.hpp"
#include "dvslam/estimation/pipeline_counters.hpp"
#include "dvslam/estimation/types.hpp"

namespace dvslam::estimation {

struct OdometryControlOptions {
  /// Floor on the variances of v and ω taken from the odometry twist covariance (m²/s², rad²/s²).
  double min_sigma_v{0.01};
  double min_sigma_w{0.01};
  /// Scale applied to the odometry twist covariance (≥ 1 makes the filter trust odometry less).
  double odometry_noise_scale{1.0};
  template <class V>
  void fields(V& v) {
    v("min_sigma_v", min_sigma_v, core::Range{0, 10});
    v("min_sigma_w", min_sigma_w, core::Range{0, 10});
    v("odometry_noise_scale", odometry_noise_scale, core::Range{0.01, 1000});
  }
};

/// One control of the prediction, applied `n` times in a row (the sub-steps of an interval).
struct ControlStep {
  Control u;
  int n{1};
};

class OdometryControls {
 public:
  /// Its part of SlamPipeline::State (checkpoints).
  struct State {
    bool has_cursor{false};
    core::TimeNs cursor_stamp_ns{0};
    core::Pose2 cursor_pose;  ///< dead-reckoned odometry pose at the cursor (odom frame)
    double last_v{0}, last_w{0};
    double nominal_dt{0};
    Eigen::Matrix2d last_M{Eigen::Matrix2d::Identity() * 1e-4};  ///< last odometry (v, ω) covariance (extrapolation)
  };

  explicit OdometryControls(OdometryControlOptions options = {}) : opt_(options) {}

  /// Forget the cursor and the samples (SlamPipeline::initialize): the next sample anchors the odometry frame.
  void reset();
  /// Add an odometry sample. Samples older than the last consumed one are ignored (counted).
  void add_odometry(const core::Odometry& odom, PipelineCounters& counters);
  /// Whether the odometry reaches t (the cursor or the newest sample is at or after it).
  bool reaches(core::TimeNs t) const;
  /// The controls from the cursor to t, in order; the cursor moves to t. Beyond the last sample the last
  /// velocity is extrapolated if `extrapolate` (then `extrapolated` is set), otherwise the cursor stays there.
  std::vector<ControlStep> controls_to(core::TimeNs t, bool extrapolate, bool& extrapolated, PipelineCounters& counters);
  /// True if t falls inside an odometry gap (consecutive samples > 3 nominal periods apart).
  bool in_odometry_gap(core::TimeNs t) const;
  /// Whether the wheel odometry covers [last frame, t] (visual_fallback: otherwise visual motion).
  bool wheel_covers(core::TimeNs t) const;
  /// After a visual step at t: re-anchor the wheel odometry at t if its samples bracket t.
  void reanchor_wheel(core::TimeNs t);

  bool has_cursor() const { return odom_cursor_.has_value(); }
  /// Stamp of the last odometry sample consumed (0 before any).
  core::TimeNs last_odometry_stamp() const { return odom_cursor_ ? odom_cursor_->stamp_ns : 0; }
  /// The last velocity (v, ω) and its covariance: what an extrapolation continues. The other motion
  /// sources of the pipeline (visual motion, constant velocity) set them too.
  double last_v() const { return last_v_; }
  double last_w() const { return last_w_; }
  void set_last_velocity(double v, double w) {
    last_v_ = v;
    last_w_ = w;
  }
  void set_last_covariance(const Eigen::Matrix2d& M) { last_M_ = M; }

  State state() const;
  void restore(const State& s);

 private:
  struct OdomSample {
    core::TimeNs stamp_ns;
    core::Pose2 pose;  ///< dead-reckoned, odom frame
    Eigen::Matrix2d M;
  };
  /// The constant velocity (v, ω) that drives from a to b; returns T.
  static double segment_velocity(const OdomSample& a, const OdomSample& b, double& v, double& w);
  /// Appends the control (v, ω) over T, sub-stepped by the nominal odometry period.
  void push_control(std::vector<ControlStep>& steps, double v, double w, double T, const Eigen::Matrix2d& M) const;
  /// Appends the controls over an odometry gap from the cursor to b (duration T).
  void push_gap_controls(std::vector<ControlStep>& steps, const OdomSample& b, double T) const;

  OdometryControlOptions opt_;
  std::optional<OdomSample> odom_cursor_;   ///< where the filter's prediction stands in odometry
  core::TimeNs last_sample_ns_{0};          ///< stamp of the last real sample consumed (not a split point)
  std::deque<OdomSample> odom_;             ///< received, not yet consumed (sorted)
  double last_v_{0}, last_w_{0};
  double nominal_dt_{0};  ///< typical odometry interval (s), learned from the stream
  Eigen::Matrix2d last_M_{Eigen::Matrix2d::Identity() * 1e-4};
  bool wheel_anchored_{true};  ///< false after a visual_fallback step until the odometry re-anchors
};

}  // namespace dvslam::estimation
