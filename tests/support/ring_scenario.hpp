#pragma once
/// A deterministic SLAM scenario for pipeline-level tests (checkpoints, the estimator session): a
/// robot on a circle among 40 landmarks, odometry every 20 ms and a frame every 100 ms, with
/// pseudo-noise that needs no RNG state.
#include <cmath>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "dvslam/core/messages.hpp"
#include "dvslam/core/pose2.hpp"
#include "dvslam/estimation/filter_factory.hpp"
#include "dvslam/estimation/measurement_models.hpp"
#include "dvslam/estimation/slam_pipeline.hpp"

namespace dvslam::test {
using namespace dvslam::estimation;

inline constexpr core::TimeNs kMs = 1'000'000;

/// Deterministic pseudo-noise in [-1, 1] (no RNG state shared between runs).
inline double noise(std::uint64_t a, std::uint64_t b) {
  std::uint64_t x = a * 0x9E3779B97F4A7C15ull ^ (b + 0x632BE59BD9B4E019ull);
  x ^= x >> 31;
  x *= 0xBF58476D1CE4E5B9ull;
  x ^= x >> 29;
  return static_cast<double>(x % 2000001) / 1e6 - 1.0;
}

/// A robot on a circle (v = 1.6 m/s, ω = 0.8 rad/s) among 40 landmarks on a ring; odometry every
/// 20 ms, a frame every 100 ms observing the landmarks within 6 m in front of it (track id = landmark).
struct RingScenario {
  static constexpr double kV = 1.6, kW = 0.8;  // a 2 m circle, one lap in 7.9 s
  std::vector<Eigen::Vector3d> landmarks;
  RingScenario() {
    for (int i = 0; i < 40; ++i) {
      const double a = 2 * M_PI * i / 40.0;
      const double r = (i % 2) ? 1.0 : 3.5;
      landmarks.emplace_back(r * std::cos(a), 2.0 + r * std::sin(a), 0.3 + 0.05 * (i % 5));
    }
  }
  static core::Pose2 true_pose(core::TimeNs t) {
    const double s = core::to_seconds(t), w = kW, v = kV;
    const double th = w * s;
    return {v / w * std::sin(th), v / w * (1 - std::cos(th)), th};
  }
  core::Odometry odometry(core::TimeNs t) const {
    // Dead-reckoned with a small deterministic scale error.
    const core::Pose2 p = true_pose(t);
    core::Odometry o;
    o.header.stamp_ns = t;
    o.position = {1.01 * p.x, 1.01 * p.y, 0};
    o.orientation = core::yaw_quaternion(p.theta * 0.99);
    o.linear.x() = kV;
    o.angular.z() = kW;
    o.twist_covariance(0, 0) = 0.02 * 0.02;
    o.twist_covariance(5, 5) = 0.02 * 0.02;
    return o;
  }
  core::FeatureFrame frame(core::TimeNs t, std::uint64_t index) const {
    const core::Pose2 r = true_pose(t);
    core::FeatureFrame f;
    f.header.stamp_ns = t;
    f.frame_index = index;
    f.baseline = 0.12;  // a stereo frame (an estimator refuses frames of the other observation kind)
    const double c = std::cos(r.theta), s = std::sin(r.theta);
    for (std::size_t i = 0; i < landmarks.size(); ++i) {
      const Eigen::Vector3d d = landmarks[i] - Eigen::Vector3d(r.x, r.y, 0);
      const Eigen::Vector3d zb(c * d.x() + s * d.y(), -s * d.x() + c * d.y(), d.z());
      if (zb.x() < 0.3 || zb.norm() > 6.0) continue;
      core::Feature feat;
      feat.has_point = true;
      feat.point_B = zb + 0.01 * Eigen::Vector3d(noise(index, 3 * i), noise(index, 3 * i + 1), noise(index, 3 * i + 2));
      feat.cov_B = Eigen::Matrix3d::Identity() * 1e-4;
      feat.track_id = i + 1;
      feat.track_length = static_cast<std::uint32_t>(index + 1);  // long enough once seen twice
      feat.descriptor[0] = static_cast<float>(i + 1);  // which landmark, and the frame that offered it
      feat.descriptor[1] = static_cast<float>(index);
      f.features.push_back(feat);
    }
    return f;
  }
};

inline SlamPipelineOptions pipeline_options() {
  SlamPipelineOptions o;
  o.min_track_length = 2;
  o.max_active_landmarks = 8;  // small window: the archive is exercised
  o.archive_unseen_frames = 3;
  return o;
}

inline std::unique_ptr<SlamPipeline> make_pipeline(const std::string& kind) {
  auto p = std::make_unique<SlamPipeline>(make_filter(kind, std::make_shared<StereoPointModel>()), pipeline_options());
  return p;
}

/// Feeds frames first..last (odometry up to each frame's stamp first, so nothing stays queued).
inline void drive(const RingScenario& sc, SlamPipeline& p, int first, int last, std::vector<FrameResult>* out = nullptr) {
  for (int k = first; k <= last; ++k) {
    const core::TimeNs tf = k * 100 * kMs;
    for (core::TimeNs t = (k - 1) * 100 * kMs + 20 * kMs; t <= tf; t += 20 * kMs) p.add_odometry(sc.odometry(t));
    auto r = p.add_frame(sc.frame(tf, static_cast<std::uint64_t>(k)), 0);
    if (out) out->insert(out->end(), r.begin(), r.end());
  }
}

}  // namespace dvslam::test
