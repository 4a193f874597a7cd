#include "dvslam/sim/odometry.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace dvslam::sim {

OdometryOptions OdometryOptions::noise_free(double rate_hz) {
  OdometryOptions o;
  o.rate_hz = rate_hz;
  o.sigma_v = 0;
  o.sigma_w = 0;
  return o;
}

void OdometryOptions::load(core::ConfigNode& n) {
  const core::Range nonneg{0.0};
  n.get("rate_hz", rate_hz, core::Range{0.0, 10000.0, false, true});
  n.get("sigma_v", sigma_v, nonneg);
  n.get("sigma_w", sigma_w, nonneg);
  n.get("sigma_v_rel", sigma_v_rel, nonneg);
  n.get("sigma_w_rel", sigma_w_rel, nonneg);
  n.get("bias_v", bias_v);
  n.get("bias_w", bias_w);
  n.get("bias_walk_v", bias_walk_v, nonneg);
  n.get("bias_walk_w", bias_walk_w, nonneg);
  n.get("scale_v", scale_v, core::Range{-0.5, 0.5});
  n.get("scale_w", scale_w, core::Range{-0.5, 0.5});
  n.get("track_width", track_width, core::Range{0.0, 10.0, false, true});
  n.get("slip_rate_hz", slip_rate_hz, nonneg);
  n.get("slip_duration_s", slip_duration_s, nonneg);
  n.get("slip_factor", slip_factor, core::Range{-1.0, 10.0});
  n.get("only_when_moving", only_when_moving);
  n.get("seed", seed);
}

void OdometryOptions::validate() const {
  const std::string where = "<odometry options>";
  core::config_check(rate_hz > 0 && std::isfinite(rate_hz), where, "rate_hz", "must be > 0");
  for (double s : {sigma_v, sigma_w, sigma_v_rel, sigma_w_rel, bias_walk_v, bias_walk_w, slip_rate_hz, slip_duration_s})
    core::config_check(s >= 0 && std::isfinite(s), where, "sigma_*", "noise parameters must be >= 0 and finite");
  core::config_check(std::isfinite(bias_v + bias_w + scale_v + scale_w + slip_factor), where, "bias_*",
                     "bias / scale / slip must be finite");
  core::config_check(track_width > 0, where, "track_width", "must be > 0");
}

OdometrySimulator::OdometrySimulator(const Trajectory& trajectory, OdometryOptions options, core::TimeNs t0_ns,
                                     std::optional<core::TimeNs> end_ns)
    : trajectory_(trajectory),
      options_(options),
      rng_(derive_seed(options.seed, 0x0D0)),
      t0_ns_(t0_ns),
      end_ns_(end_ns.value_or(trajectory.duration_ns())) {
  options_.validate();
  period_ns_ = std::max<core::TimeNs>(1, core::from_seconds(1.0 / options_.rate_hz));
}

std::optional<OdometrySample> OdometrySimulator::next() {
  // Stamps from the sample index (not by accumulation), so long runs do not drift.
  const core::TimeNs t = t0_ns_ + static_cast<core::TimeNs>(std::llround(static_cast<double>(k_) * 1e9 / options_.rate_hz));
  if (t > end_ns_) return std::nullopt;
  const double dt = k_ == 0 ? 0.0 : 1.0 / options_.rate_hz;
  ++k_;
  const TrajectoryState st = trajectory_.state(t);
  OdometrySample s;
  s.t_ns = t;
  s.v_true = st.v;
  s.w_true = st.w;
  const auto& o = options_;
  // Bias random walk (continuous-time density → per-step σ √dt).
  if (dt > 0) {
    walk_v_ += o.bias_walk_v * std::sqrt(dt) * rng_.normal();
    walk_w_ += o.bias_walk_w * std::sqrt(dt) * rng_.normal();
  }
  // Slip events: Poisson arrivals; during an event one wheel over-reports its speed.
  if (o.slip_rate_hz > 0 && t >= slip_until_ns_ && dt > 0) {
    if (rng_.uniform() < 1.0 - std::exp(-o.slip_rate_hz * dt)) {
      slip_until_ns_ = t + core::from_seconds(o.slip_duration_s);
      slip_wheel_ = rng_.uniform() < 0.5 ? -1 : 1;
    }
  }
  double v = st.v, w = st.w;
  s.slipping = t < slip_until_ns_;
  if (s.slipping) {
    double vl = v - 0.5 * w * o.track_width, vr = v + 0.5 * w * o.track_width;
    if (slip_wheel_ < 0) vl *= 1.0 + o.slip_factor;
    else vr *= 1.0 + o.slip_factor;
    v = 0.5 * (vl + vr);
    w = (vr - vl) / o.track_width;
  }
  const double nv = rng_.normal(), nw = rng_.normal();  // always drawn: the stream does not depend on motion
  const bool at_rest = st.v == 0.0 && st.w == 0.0;
  if (o.only_when_moving && at_rest) {
    s.v = 0;
    s.w = 0;
    return s;
  }
  s.v = (1.0 + o.scale_v) * v + o.bias_v + walk_v_ + (o.sigma_v + o.sigma_v_rel * std::abs(st.v)) * nv;
  s.w = (1.0 + o.scale_w) * w + o.bias_w + walk_w_ + (o.sigma_w + o.sigma_w_rel * std::abs(st.w)) * nw;
  return s;
}

std::vector<OdometrySample> OdometrySimulator::generate_all() {
  std::vector<OdometrySample> out;
  while (auto s = next()) out.push_back(*s);
  return out;
}

std::vector<core::Pose2> dead_reckon(const std::vector<OdometrySample>& samples, const core::Pose2& start, bool midpoint,
                                     bool use_true) {
  std::vector<core::Pose2> out;
  out.reserve(samples.size());
  if (samples.empty()) return out;
  double x = start.x, y = start.y, th = start.theta;
  out.push_back(start);
  for (std::size_t k = 0; k + 1 < samples.size(); ++k) {
    const double T = core::to_seconds(samples[k + 1].t_ns - samples[k].t_ns);
    double v = use_true ? samples[k].v_true : samples[k].v;
    double w = use_true ? samples[k].w_true : samples[k].w;
    double th_pos = th;
    if (midpoint) {
      const double v1 = use_true ? samples[k + 1].v_true : samples[k + 1].v;
      const double w1 = use_true ? samples[k + 1].w_true : samples[k + 1].w;
      v = 0.5 * (v + v1);
      w = 0.5 * (w + w1);
      th_pos = th + 0.5 * T * w;
    }
    // §2: x += T v cos θ, y += T v sin θ, θ += T ω.
    x += T * v * std::cos(th_pos);
    y += T * v * std::sin(th_pos);
    th = core::wrap_angle(th + T * w);
    out.emplace_back(x, y, th);
  }
  return out;
}

}  // namespace dvslam::sim
