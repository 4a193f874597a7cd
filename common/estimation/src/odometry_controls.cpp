#include "dvslam/estimation/odometry_controls.hpp"

#include <algorithm>
#include <cmath>

namespace dvslam::estimation {

void OdometryControls::reset() {
  odom_cursor_.reset();
  odom_.clear();
  wheel_anchored_ = true;
}

void OdometryControls::add_odometry(const core::Odometry& odom, PipelineCounters& counters) {
  OdomSample s;
  s.stamp_ns = odom.header.stamp_ns;
  s.pose = odom.pose2();
  const double sv = std::max(opt_.min_sigma_v, std::sqrt(std::max(0.0, odom.twist_covariance(0, 0))));
  const double sw = std::max(opt_.min_sigma_w, std::sqrt(std::max(0.0, odom.twist_covariance(5, 5))));
  s.M = Eigen::Vector2d(sv * sv, sw * sw).asDiagonal();
  s.M *= opt_.odometry_noise_scale;
  ++counters.odometry;
  if (!odom_cursor_) {
    odom_cursor_ = s;  // anchors the odometry frame: no motion before the first sample
    last_sample_ns_ = s.stamp_ns;
    last_M_ = s.M;
    return;
  }
  const core::TimeNs newest = odom_.empty() ? odom_cursor_->stamp_ns : odom_.back().stamp_ns;
  if (s.stamp_ns <= odom_cursor_->stamp_ns) {
    ++counters.odometry_out_of_order;
    return;
  }
  if (s.stamp_ns > newest) {
    odom_.push_back(s);
  } else {
    // Late but newer than what was consumed: insert in order (duplicates dropped).
    auto it = std::lower_bound(odom_.begin(), odom_.end(), s.stamp_ns,
                               [](const OdomSample& a, core::TimeNs t) { return a.stamp_ns < t; });
    if (it != odom_.end() && it->stamp_ns == s.stamp_ns) {
      ++counters.odometry_out_of_order;
      return;
    }
    odom_.insert(it, s);
  }
}

bool OdometryControls::reaches(core::TimeNs t) const {
  if (!odom_cursor_) return false;
  if (odom_cursor_->stamp_ns >= t) return true;
  return !odom_.empty() && odom_.back().stamp_ns >= t;
}

namespace {
/// Unicycle (Euler, §2) step of an odometry-frame pose: the bridge's own integration.
core::Pose2 advance(const core::Pose2& p, double v, double w, double T) {
  return {p.x + T * v * std::cos(p.theta), p.y + T * v * std::sin(p.theta), p.theta + T * w};
}
/// Sub-steps of a control over T: one per nominal odometry period `step` (one if T ≤ 1.5 step).
int substeps(double T, double step) {
  if (step <= 0) return 1;
  return T > 1.5 * step ? std::clamp(static_cast<int>(std::ceil(T / step - 1e-6)), 1, 10000) : 1;
}
/// The odometry-frame pose after (v, ω) for T, integrated exactly as the filter is predicted.
core::Pose2 advance_substepped(core::Pose2 p, double v, double w, double T, double step) {
  const int n = substeps(T, step);
  for (int i = 0; i < n; ++i) p = advance(p, v, w, T / n);
  return p;
}
}  // namespace

// One control per nominal odometry period: a long interval (lost samples, extrapolation) is
// sub-stepped, so the Euler integration follows the arc and Q grows linearly with its length
// (a random walk), as it would have with every sample received.
void OdometryControls::push_control(std::vector<ControlStep>& steps, double v, double w, double T, const Eigen::Matrix2d& M) const {
  if (T <= 0) return;
  const int n = substeps(T, nominal_dt_);
  Control u;
  u.v = v;
  u.w = w;
  u.dt = T / n;
  u.M = M;
  steps.push_back({u, n});
}

double OdometryControls::segment_velocity(const OdomSample& a, const OdomSample& b, double& v, double& w) {
  const double T = core::to_seconds(b.stamp_ns - a.stamp_ns);
  const core::Pose2 d = core::Pose2::between(a.pose, b.pose);
  // Arc length from the chord of a constant-curvature motion: |Δ| / sinc(Δθ/2).
  const double half = 0.5 * d.theta;
  const double sinc = std::abs(half) < 1e-6 ? 1.0 - half * half / 6.0 : std::sin(half) / half;
  const double arc = std::hypot(d.x, d.y) / std::max(sinc, 1e-3);
  v = (d.x >= 0 ? arc : -arc) / T;
  w = d.theta / T;
  return T;
}

void OdometryControls::push_gap_controls(std::vector<ControlStep>& steps, const OdomSample& b, double T) const {
  // Lost samples or a restart from a checkpoint: only the dead-reckoned relative pose over the gap
  // is known, and a constant-curvature arc reproduces it only if the robot drove one (through a
  // corner followed by a straight it misses the endpoint by a good part of the turn radius).
  // Rotate toward the chord, drive it, rotate to the final heading: exact for any path, with the
  // time (hence Q) shared in proportion to each part (1 rad weighs like 1 m).
  const core::Pose2 d = core::Pose2::between(odom_cursor_->pose, b.pose);
  const double chord = std::hypot(d.x, d.y);
  double phi1 = chord > 1e-9 ? std::atan2(d.y, d.x) : 0.0;
  double dist = chord;
  if (phi1 > 0.5 * M_PI) {  // the chord points backwards: reverse along it
    phi1 -= M_PI;
    dist = -chord;
  } else if (phi1 < -0.5 * M_PI) {
    phi1 += M_PI;
    dist = -chord;
  }
  const double phi2 = core::wrap_angle(d.theta - phi1);
  const double weight = std::abs(phi1) + std::abs(phi2) + chord;
  if (weight < 1e-12) {
    push_control(steps, 0.0, 0.0, T, b.M);
  } else {
    const double T1 = T * std::abs(phi1) / weight, T2 = T * chord / weight, T3 = T - T1 - T2;
    if (T1 > 0) push_control(steps, 0.0, phi1 / T1, T1, b.M);
    if (T2 > 0) push_control(steps, dist / T2, 0.0, T2, b.M);
    if (T3 > 0) push_control(steps, 0.0, phi2 / T3, T3, b.M);
  }
}

std::vector<ControlStep> OdometryControls::controls_to(core::TimeNs t, bool extrapolate, bool& extrapolated,
                                                       PipelineCounters& counters) {
  std::vector<ControlStep> steps;
  extrapolated = false;
  if (!odom_cursor_) return steps;
  // Whole odometry intervals up to t.
  while (!odom_.empty() && odom_.front().stamp_ns <= t) {
    const OdomSample b = odom_.front();
    odom_.pop_front();
    double v = 0, w = 0;
    const double T = segment_velocity(*odom_cursor_, b, v, w);
    // The sample period is learned from real samples only: after a frame split the interval to the
    // next sample is a fraction of it (10 Hz odometry at the camera rate learned 4 ms and then took
    // every interval for a gap).
    const double Ts = core::to_seconds(b.stamp_ns - last_sample_ns_);
    const bool gap = nominal_dt_ > 0 && Ts > 3.0 * nominal_dt_;
    if (nominal_dt_ <= 0) {
      nominal_dt_ = Ts;
    } else if (Ts > 0.5 * nominal_dt_ && Ts < 1.5 * nominal_dt_) {
      nominal_dt_ = 0.9 * nominal_dt_ + 0.1 * Ts;
    }
    last_sample_ns_ = b.stamp_ns;
    if (gap) {
      ++counters.odometry_gaps;
      push_gap_controls(steps, b, T);
    } else {
      push_control(steps, v, w, T, b.M);
    }
    last_v_ = v;
    last_w_ = w;
    last_M_ = b.M;
    odom_cursor_ = b;
  }
  if (odom_cursor_->stamp_ns >= t) return steps;
  const double T = core::to_seconds(t - odom_cursor_->stamp_ns);
  if (!odom_.empty()) {
    // Split the interval that contains t.
    double v = 0, w = 0;
    segment_velocity(*odom_cursor_, odom_.front(), v, w);
    push_control(steps, v, w, T, odom_.front().M);
    odom_cursor_ = OdomSample{t, advance_substepped(odom_cursor_->pose, v, w, T, nominal_dt_), odom_.front().M};
    return steps;
  }
  if (!extrapolate) return steps;
  // No odometry reaches t: extrapolate the last velocity (the next real sample corrects it, since its
  // dead-reckoned pose is differenced against this extrapolated cursor).
  push_control(steps, last_v_, last_w_, T, last_M_ * 4.0);
  odom_cursor_ = OdomSample{t, advance_substepped(odom_cursor_->pose, last_v_, last_w_, T, nominal_dt_), last_M_};
  extrapolated = true;
  return steps;
}

bool OdometryControls::in_odometry_gap(core::TimeNs t) const {
  if (!odom_cursor_ || odom_cursor_->stamp_ns >= t) return false;
  double nominal = nominal_dt_;
  if (nominal <= 0) {  // not learned yet: the smallest interval queued
    core::TimeNs prev = last_sample_ns_;
    for (const auto& s : odom_) {
      const double dt = core::to_seconds(s.stamp_ns - prev);
      if (dt > 0 && (nominal <= 0 || dt < nominal)) nominal = dt;
      prev = s.stamp_ns;
    }
    if (nominal <= 0) return false;
  }
  core::TimeNs before = last_sample_ns_;
  for (const auto& s : odom_) {
    if (s.stamp_ns >= t) return core::to_seconds(s.stamp_ns - before) > 3.0 * nominal;
    before = s.stamp_ns;
  }
  return false;
}

bool OdometryControls::wheel_covers(core::TimeNs t) const { return wheel_anchored_ && reaches(t) && !in_odometry_gap(t); }

void OdometryControls::reanchor_wheel(core::TimeNs t) {
  // The samples that bracket t (the last at or before it, the first after it), if no gap lies between.
  std::optional<OdomSample> a;
  while (!odom_.empty() && odom_.front().stamp_ns <= t) {
    a = odom_.front();
    odom_.pop_front();
  }
  if (!a && odom_cursor_ && wheel_anchored_ && odom_cursor_->stamp_ns <= t) a = odom_cursor_;
  const double gap_s = 3.0 * (nominal_dt_ > 0 ? nominal_dt_ : 0.1);
  if (a && !odom_.empty() && core::to_seconds(odom_.front().stamp_ns - a->stamp_ns) <= gap_s) {
    const OdomSample& b = odom_.front();
    const double s = static_cast<double>(t - a->stamp_ns) / static_cast<double>(b.stamp_ns - a->stamp_ns);
    const core::Pose2 d = core::Pose2::between(a->pose, b.pose);
    const core::Pose2 p = a->pose * core::Pose2(s * d.x, s * d.y, s * d.theta);
    odom_cursor_ = OdomSample{t, p, b.M};
    last_sample_ns_ = a->stamp_ns;
    wheel_anchored_ = true;
    return;
  }
  if (a && a->stamp_ns == t) {
    odom_cursor_ = OdomSample{t, a->pose, a->M};
    last_sample_ns_ = t;
    wheel_anchored_ = true;
    return;
  }
  // Not covered (yet): the next frames stay visual until the odometry brackets one of them.
  if (odom_cursor_) odom_cursor_->stamp_ns = t;
  wheel_anchored_ = false;
}

OdometryControls::State OdometryControls::state() const {
  State s;
  s.has_cursor = odom_cursor_.has_value();
  if (odom_cursor_) {
    s.cursor_stamp_ns = odom_cursor_->stamp_ns;
    s.cursor_pose = odom_cursor_->pose;
  }
  s.last_v = last_v_;
  s.last_w = last_w_;
  s.nominal_dt = nominal_dt_;
  s.last_M = last_M_;
  return s;
}

void OdometryControls::restore(const State& s) {
  odom_.clear();
  odom_cursor_.reset();
  last_M_ = s.last_M;
  if (s.has_cursor) odom_cursor_ = OdomSample{s.cursor_stamp_ns, s.cursor_pose, last_M_};
  last_sample_ns_ = s.has_cursor ? s.cursor_stamp_ns : 0;
  last_v_ = s.last_v;
  last_w_ = s.last_w;
  nominal_dt_ = s.nominal_dt;
  wheel_anchored_ = true;
}

}  // namespace dvslam::estimation
