#include "dvslam/sim/paper_scenario.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>
#include <stdexcept>

#include "dvslam/core/options.hpp"

namespace dvslam::sim {
PaperScenarioOptions PaperScenarioOptions::paper() { return {}; }

PaperScenarioOptions PaperScenarioOptions::paper_mismatch() {
  PaperScenarioOptions o;
  o.mismatch.enabled = true;
  return o;
}

PaperScenarioOptions PaperScenarioOptions::named(const std::string& name) {
  if (name == "paper") return paper();
  if (name == "paper-mismatch") return paper_mismatch();
  throw std::invalid_argument("unknown scenario '" + name + "' (known: paper, paper-mismatch)");
}

void PaperScenarioOptions::load(core::ConfigNode& n) {
  n.get("width", width, core::Range{1.0, 1e4});
  n.get("height", height, core::Range{1.0, 1e4});
  n.get("num_landmarks", num_landmarks, core::Range{0, 1e6});
  n.get("landmark_z_min", landmark_z_min);
  n.get("landmark_z_max", landmark_z_max);
  n.get("dt", dt, core::Range{1e-4, 10.0});
  n.get("laps", laps, core::Range{1, 1000});
  n.get("waypoints_per_lap", waypoints_per_lap, core::Range{3, 1000});
  n.get("path_margin", path_margin, core::Range{0.0, 1e4});
  n.get("speed", speed, core::Range{0.0, 100.0, false, true});
  n.get("max_turn_rate", max_turn_rate, core::Range{0.0, 100.0, false, true});
  n.get("max_range", max_range, core::Range{0.0, 1e4, false, true});
  n.get("min_range", min_range, core::Range{0.0, 1e4});
  n.get("fov_deg", fov_deg, core::Range{1.0, 360.0});
  if (n.has("noise")) {
    auto c = n.child("noise");
    c.get("sigma_v", noise.sigma_v, core::Range{0.0, 100.0});
    c.get("sigma_w", noise.sigma_w, core::Range{0.0, 100.0});
    std::vector<double> s;
    if (c.get("sigma_z", s)) {
      if (s.size() != 3) c.fail("sigma_z", "must have 3 elements");
      noise.sigma_z = Eigen::Vector3d(s[0], s[1], s[2]);
    }
  }
  if (n.has("mismatch")) {
    auto c = n.child("mismatch");
    c.get("enabled", mismatch.enabled);
    c.get("odometry_ar_coefficient", mismatch.odometry_ar_coefficient, core::Range{0.0, 1.0, true});
    c.get("odometry_scale_bias", mismatch.odometry_scale_bias, core::Range{-0.5, 0.5});
    c.get("measurement_noise_factor", mismatch.measurement_noise_factor, core::Range{0.0, 100.0});
    c.get("student_t_dof", mismatch.student_t_dof, core::Range{2.0, 1e6, true});
    c.get("outlier_probability", mismatch.outlier_probability, core::Range{0.0, 1.0});
  }
  core::validate_loaded(n, *this);
}

void PaperScenarioOptions::validate() const {
  core::config_check(landmark_z_max >= landmark_z_min, "<paper scenario>", "landmark_z_max", "must be >= landmark_z_min");
  core::config_check(2.0 * path_margin < std::min(width, height), "<paper scenario>", "path_margin", "leaves no room for the path");
  core::config_check(min_range < max_range, "<paper scenario>", "min_range", "must be < max_range");
  core::config_check((noise.sigma_z.array() > 0.0).all(), "<paper scenario>", "noise.sigma_z", "must be > 0");
  core::config_check(noise.sigma_v > 0.0 && noise.sigma_w > 0.0, "<paper scenario>", "noise.sigma_v", "sigma_v and sigma_w must be > 0");
  core::config_check(!mismatch.enabled || mismatch.student_t_dof > 2.0, "<paper scenario>", "mismatch.student_t_dof",
                     "must be > 2 (finite variance)");
}

PaperRun generate_paper_run(const PaperScenarioOptions& o, std::uint64_t seed) {
  o.validate();
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> U01(0.0, 1.0);
  std::normal_distribution<double> N01(0.0, 1.0);
  auto U = [&](double lo, double hi) { return lo + (hi - lo) * U01(rng); };

  PaperRun run;
  run.assumed_noise = o.noise;
  auto& seq = run.sequence;
  seq.name = o.mismatch.enabled ? "paper-mismatch" : "paper";

  // Landmarks: uniform in the area, at heights in [z_min, z_max]; ids 1..N.
  for (int i = 0; i < o.num_landmarks; ++i) {
    estimation::TruthLandmark lm;
    lm.id = static_cast<std::uint64_t>(i + 1);
    lm.position = Eigen::Vector3d(U(0.0, o.width), U(0.0, o.height), U(o.landmark_z_min, o.landmark_z_max));
    seq.landmarks.push_back(lm);
  }

  // The random anticlockwise path: waypoints on jittered ellipses around the centre, lap after lap.
  const Eigen::Vector2d c(0.5 * o.width, 0.5 * o.height);
  const double ax = 0.5 * o.width - o.path_margin, ay = 0.5 * o.height - o.path_margin;
  std::vector<Eigen::Vector2d> waypoints;
  const int K = o.waypoints_per_lap;
  for (int lap = 0; lap < o.laps; ++lap) {
    for (int k = 0; k < K; ++k) {
      const double phi = 2.0 * std::numbers::pi * (k + U(-0.25, 0.25)) / K;
      const double rho = U(0.55, 1.0);
      waypoints.emplace_back(c.x() + rho * ax * std::cos(phi), c.y() + rho * ay * std::sin(phi));
    }
  }
  waypoints.push_back(waypoints.front());  // close the last lap
  const Eigen::Vector2d w0 = waypoints.front(), w1 = waypoints[1];
  core::Pose2 truth(w0.x(), w0.y(), std::atan2(w1.y() - w0.y(), w1.x() - w0.x()));
  seq.start_pose = truth;
  seq.start_covariance = Eigen::Matrix3d::Identity() * 1e-9;

  const core::TimeNs dt_ns = core::from_seconds(o.dt);
  const double dt = core::to_seconds(dt_ns);
  const Eigen::Matrix2d M_density = Eigen::Vector2d(o.noise.sigma_v * o.noise.sigma_v, o.noise.sigma_w * o.noise.sigma_w).asDiagonal() * dt;
  const estimation::MatX6 R = o.noise.sigma_z.cwiseAbs2().asDiagonal();
  const double half_fov = 0.5 * o.fov_deg * std::numbers::pi / 180.0;
  const auto& mm = o.mismatch;
  const double t_scale = mm.enabled ? mm.measurement_noise_factor / std::sqrt(mm.student_t_dof / (mm.student_t_dof - 2.0)) : 1.0;
  std::chi_squared_distribution<double> chi2(mm.enabled ? mm.student_t_dof : 3.0);
  auto student_t = [&]() { return N01(rng) / std::sqrt(chi2(rng) / mm.student_t_dof); };

  seq.t0_ns = 0;
  seq.ground_truth.push_back({0, truth});
  std::size_t target = 1;
  double n_v = 0.0, n_w = 0.0;  // AR(1) odometry noise states
  const int max_steps = 200000;
  for (int k = 0; k < max_steps && target < waypoints.size(); ++k) {
    // Pure-pursuit-like controller towards the current waypoint.
    const Eigen::Vector2d to = waypoints[target] - truth.translation();
    if (to.norm() < 1.0) {
      ++target;
      if (target >= waypoints.size()) break;
    }
    const Eigen::Vector2d to2 = waypoints[target] - truth.translation();
    const double herr = core::wrap_angle(std::atan2(to2.y(), to2.x()) - truth.theta);
    const double w_true = std::clamp(1.5 * herr, -o.max_turn_rate, o.max_turn_rate);
    const double v_true = o.speed * std::max(0.2, std::cos(herr));

    // Measured controls.
    double v_meas, w_meas;
    if (!mm.enabled) {
      v_meas = v_true + o.noise.sigma_v * N01(rng);
      w_meas = w_true + o.noise.sigma_w * N01(rng);
    } else {
      const double a = mm.odometry_ar_coefficient, b = std::sqrt(1.0 - a * a);
      n_v = a * n_v + b * o.noise.sigma_v * N01(rng);
      n_w = a * n_w + b * o.noise.sigma_w * N01(rng);
      v_meas = (1.0 + mm.odometry_scale_bias) * v_true + n_v;
      w_meas = w_true + n_w;
    }
    const core::TimeNs t_k = static_cast<core::TimeNs>(k) * dt_ns;
    seq.controls.push_back({t_k, v_meas, w_meas, M_density});

    // True motion (§2, the model the filters use).
    truth = core::Pose2(truth.x + dt * v_true * std::cos(truth.theta), truth.y + dt * v_true * std::sin(truth.theta),
                        truth.theta + dt * w_true);
    const core::TimeNs t_next = t_k + dt_ns;
    seq.ground_truth.push_back({t_next, truth});

    // The frame at t_k+1: every landmark inside range and field of view.
    estimation::ObservationFrame frame;
    frame.t_ns = t_next;
    const double cth = std::cos(truth.theta), sth = std::sin(truth.theta);
    for (const auto& lm : seq.landmarks) {
      const double dx = lm.position.x() - truth.x, dy = lm.position.y() - truth.y;
      const Eigen::Vector3d p_B(cth * dx + sth * dy, -sth * dx + cth * dy, lm.position.z());
      const double range = std::hypot(p_B.x(), p_B.y());
      if (p_B.x() <= 0.0 || range > o.max_range || range < o.min_range) continue;
      if (std::abs(std::atan2(p_B.y(), p_B.x())) > half_fov) continue;
      estimation::Observation obs;
      obs.landmark_id = lm.id;
      obs.R = R;
      Eigen::Vector3d z = p_B;
      if (!mm.enabled) {
        for (int i = 0; i < 3; ++i) z(i) += o.noise.sigma_z(i) * N01(rng);
      } else if (U01(rng) < mm.outlier_probability) {
        const double rr = U(o.min_range, o.max_range), bb = U(-half_fov, half_fov);
        z = Eigen::Vector3d(rr * std::cos(bb), rr * std::sin(bb), U(o.landmark_z_min, o.landmark_z_max));
      } else {
        for (int i = 0; i < 3; ++i) z(i) += t_scale * o.noise.sigma_z(i) * student_t();
      }
      obs.z = z;
      frame.observations.push_back(std::move(obs));
    }
    seq.frames.push_back(std::move(frame));
  }
  seq.end_ns = seq.ground_truth.back().t_ns;
  return run;
}

}  // namespace dvslam::sim
