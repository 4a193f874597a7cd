#include "dvslam/datasets/mrclam_sequence.hpp"

#include <algorithm>
#include <cmath>

#include "dvslam/core/options.hpp"

namespace dvslam::datasets {
void MrclamSequenceOptions::load(core::ConfigNode& n) {
  const core::Range nonneg{0.0, 1e6};
  n.get("sigma_v", sigma_v, nonneg);
  n.get("sigma_w", sigma_w, nonneg);
  n.get("sigma_v_per_v", sigma_v_per_v, nonneg);
  n.get("sigma_w_per_w", sigma_w_per_w, nonneg);
  n.get("sigma_w_per_v", sigma_w_per_v, nonneg);
  n.get("sigma_range", sigma_range, nonneg);
  n.get("sigma_range_per_m", sigma_range_per_m, nonneg);
  n.get("sigma_bearing", sigma_bearing, nonneg);
  n.get("max_init_range", max_init_range, core::Range{0.0, 1e9});
  n.get("start_sigma_xy", start_sigma_xy, nonneg);
  n.get("start_sigma_theta", start_sigma_theta, nonneg);
  core::validate_loaded(n, *this);
}

void MrclamSequenceOptions::validate() const {
  core::config_check(sigma_v > 0.0 && sigma_w > 0.0, "<mrclam options>", "sigma_v", "sigma_v and sigma_w must be > 0");
  core::config_check(sigma_range > 0.0 && sigma_bearing > 0.0, "<mrclam options>", "sigma_range", "sigma_range and sigma_bearing must be > 0");
  core::config_check(start_sigma_xy > 0.0 && start_sigma_theta > 0.0, "<mrclam options>", "start_sigma_xy", "start sigmas must be > 0");
}

core::Result<estimation::Sequence> mrclam_sequence(const MrclamDataset& d, const MrclamRobotData& r, const MrclamSequenceOptions& o) {
  o.validate();
  if (r.odometry.empty()) return core::make_error("input", "robot " + std::to_string(r.robot) + ": no odometry");
  if (r.groundtruth.empty()) return core::make_error("input", "robot " + std::to_string(r.robot) + ": no ground truth");
  estimation::Sequence seq;
  seq.name = "mrclam robot " + std::to_string(r.robot);
  seq.t0_ns = r.odometry.front().t_ns;
  seq.end_ns = r.odometry.back().t_ns;
  // Start at the ground truth interpolated at the first odometry sample (or the first truth sample
  // when the truth starts later).
  const auto& gt = r.groundtruth;
  auto it = std::lower_bound(gt.begin(), gt.end(), seq.t0_ns, [](const MrclamPose& p, core::TimeNs t) { return p.t_ns < t; });
  if (it == gt.end()) return core::make_error("input", "robot " + std::to_string(r.robot) + ": truth ends before the odometry starts");
  if (it == gt.begin() || it->t_ns == seq.t0_ns) {
    seq.start_pose = it->pose;
  } else {
    const auto& a = *(it - 1);
    const auto& b = *it;
    const double s = static_cast<double>(seq.t0_ns - a.t_ns) / static_cast<double>(b.t_ns - a.t_ns);
    seq.start_pose = core::Pose2(a.pose.x + s * (b.pose.x - a.pose.x), a.pose.y + s * (b.pose.y - a.pose.y),
                                 a.pose.theta + s * core::wrap_angle(b.pose.theta - a.pose.theta));
  }
  seq.start_covariance =
      Eigen::Vector3d(o.start_sigma_xy * o.start_sigma_xy, o.start_sigma_xy * o.start_sigma_xy, o.start_sigma_theta * o.start_sigma_theta)
          .asDiagonal();
  for (const auto& od : r.odometry) {
    estimation::ControlSample c;
    c.t_ns = od.t_ns;
    c.v = od.v;
    c.w = od.w;
    const double qv = o.sigma_v * o.sigma_v + std::pow(o.sigma_v_per_v * od.v, 2);
    const double qw = o.sigma_w * o.sigma_w + std::pow(o.sigma_w_per_w * od.w, 2) + std::pow(o.sigma_w_per_v * od.v, 2);
    c.M_density = Eigen::Vector2d(qv, qw).asDiagonal();  // × 1 s
    seq.controls.push_back(c);
  }
  for (const auto& m : r.measurements) {
    if (m.t_ns < seq.t0_ns || m.t_ns > seq.end_ns) continue;
    if (seq.frames.empty() || seq.frames.back().t_ns != m.t_ns) seq.frames.push_back({m.t_ns, {}});
    estimation::Observation obs;
    obs.landmark_id = static_cast<std::uint64_t>(m.subject);
    obs.z.resize(2);
    obs.z << m.range, m.bearing;
    const double sr = o.sigma_range + o.sigma_range_per_m * std::max(0.0, m.range);
    obs.R = estimation::MatX6::Zero(2, 2);
    obs.R(0, 0) = sr * sr;
    obs.R(1, 1) = o.sigma_bearing * o.sigma_bearing;
    seq.frames.back().observations.push_back(std::move(obs));
  }
  for (const auto& p : gt) seq.ground_truth.push_back({p.t_ns, p.pose});
  for (const auto& l : d.landmarks) seq.landmarks.push_back({static_cast<std::uint64_t>(l.subject), Eigen::Vector3d(l.x, l.y, 0.0)});
  return seq;
}

}  // namespace dvslam::datasets
