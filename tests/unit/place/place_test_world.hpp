#pragma once
// A small synthetic world for the place-recognition tests: landmarks with a base descriptor around a
// circular path driven twice; each frame sees the landmarks in its field of view as stereo-like 3D points
// (depth-dependent noise) with noisy descriptors. Lap 2 is offset from lap 1 and has fresh track ids,
// as a tracker would assign on a revisit.
#include <Eigen/Geometry>
#include <cmath>
#include <random>
#include <vector>

#include "dvslam/core/messages.hpp"
#include "dvslam/core/pose2.hpp"

namespace dvslam::place::testing {

struct WorldLandmark {
  Eigen::Vector3d p_W;
  core::Descriptor d;
};

struct WorldFrame {
  core::FeatureFrame frame;
  core::Pose2 pose;                        // true T_W_B
  std::vector<std::uint64_t> landmark_of;  // per feature: true landmark id (0 = clutter)
  int lap{0};
};

inline core::Descriptor random_unit(std::mt19937_64& rng) {
  std::normal_distribution<float> n(0.f, 1.f);
  core::Descriptor d;
  float s = 0;
  for (auto& x : d) {
    x = std::abs(n(rng));  // SURF-like: mostly non-negative components (Σ|dx|, Σ|dy|)
    s += x * x;
  }
  for (auto& x : d) x /= std::sqrt(s);
  return d;
}

inline core::Descriptor perturb(const core::Descriptor& d, float sigma, std::mt19937_64& rng) {
  std::normal_distribution<float> n(0.f, sigma);
  core::Descriptor o = d;
  float s = 0;
  for (auto& x : o) {
    x += n(rng);
    s += x * x;
  }
  for (auto& x : o) x /= std::sqrt(s);
  return o;
}

struct WorldOptions {
  int landmarks{1500};
  double radius{5.0};  // m, path radius
  int frames_per_lap{64};
  int laps{2};
  double lap2_offset{0.25};  // m, radial offset of lap 2
  double lap2_yaw{0.08};     // rad, heading offset of lap 2
  float descriptor_sigma{0.02f};
  double max_range{8.0};
  double half_fov{0.6};  // rad
  int clutter{10};       // random never-seen-again features per frame
  std::uint64_t seed{42};
};

struct World {
  std::vector<WorldLandmark> landmarks;  // id = index + 1
  std::vector<WorldFrame> frames;
};

inline World make_world(const WorldOptions& o) {
  std::mt19937_64 rng(o.seed);
  std::uniform_real_distribution<double> U(0, 1);
  World w;
  for (int i = 0; i < o.landmarks; ++i) {
    const double r = o.radius + (U(rng) < 0.5 ? -1 : 1) * (1.0 + 5.0 * U(rng));
    const double a = 2 * M_PI * U(rng);
    w.landmarks.push_back(
        {Eigen::Vector3d(std::abs(r) * std::cos(a), std::abs(r) * std::sin(a), 2.5 * U(rng)), random_unit(rng)});
  }
  std::normal_distribution<double> N01(0, 1);
  std::uint64_t index = 0;
  for (int lap = 0; lap < o.laps; ++lap) {
    for (int f = 0; f < o.frames_per_lap; ++f, ++index) {
      const double a = 2 * M_PI * f / o.frames_per_lap;
      const double r = o.radius + (lap > 0 ? o.lap2_offset : 0.0);
      core::Pose2 pose{r * std::cos(a), r * std::sin(a), core::wrap_angle(a + M_PI / 2 + (lap > 0 ? o.lap2_yaw : 0.0))};
      WorldFrame wf;
      wf.pose = pose;
      wf.lap = lap;
      auto& fr = wf.frame;
      fr.header.stamp_ns = static_cast<core::TimeNs>(index) * 1'000'000'000;
      fr.header.frame_id = "base_link";
      fr.frame_index = index;
      fr.fx = fr.fy = 400;
      fr.cx = 320;
      fr.cy = 240;
      fr.baseline = 0.12;
      fr.T_B_C.linear() = core::R_B_C_forward();
      fr.T_B_C.translation() = Eigen::Vector3d(0, 0, 1.0);
      const core::Isometry3 T_W_B = core::to_isometry(pose);
      const core::Isometry3 T_B_W = T_W_B.inverse();
      auto add = [&](const Eigen::Vector3d& p_B, const core::Descriptor& d, std::uint64_t lm, std::uint64_t track) {
        const double depth = p_B.x();
        // Stereo-like noise: σ along the viewing direction grows with depth², 1 cm across (§3.2).
        const Eigen::Vector3d ray = p_B.normalized();
        const double s_along = 0.004 * depth * depth, s_across = 0.01;
        Eigen::Matrix3d C = s_across * s_across * Eigen::Matrix3d::Identity() +
                            (s_along * s_along - s_across * s_across) * ray * ray.transpose();
        Eigen::LLT<Eigen::Matrix3d> llt(C);
        const Eigen::Vector3d noisy = p_B + llt.matrixL() * Eigen::Vector3d(N01(rng), N01(rng), N01(rng));
        const Eigen::Vector3d p_C = fr.T_B_C.inverse() * noisy;
        core::Feature ft;
        ft.u = static_cast<float>(fr.fx * p_C.x() / p_C.z() + fr.cx);
        ft.v = static_cast<float>(fr.fy * p_C.y() / p_C.z() + fr.cy);
        ft.scale = 2.0f;
        ft.laplacian = 1;
        ft.descriptor = perturb(d, o.descriptor_sigma, rng);
        ft.has_point = true;
        ft.point_B = noisy;
        ft.cov_B = C;
        ft.ray_B = ray;
        ft.track_id = track;
        fr.features.push_back(ft);
        wf.landmark_of.push_back(lm);
      };
      for (std::size_t i = 0; i < w.landmarks.size(); ++i) {
        const Eigen::Vector3d p_B = T_B_W * w.landmarks[i].p_W;
        if (p_B.x() < 0.5 || p_B.norm() > o.max_range || std::abs(std::atan2(p_B.y(), p_B.x())) > o.half_fov) continue;
        const std::uint64_t id = i + 1;
        add(p_B, w.landmarks[i].d, id, id + static_cast<std::uint64_t>(lap) * 1'000'000);
      }
      for (int c = 0; c < o.clutter; ++c) {
        const double depth = 1 + 6 * U(rng), bearing = (2 * U(rng) - 1) * o.half_fov;
        add(Eigen::Vector3d(depth * std::cos(bearing), depth * std::sin(bearing), 2 * U(rng)), random_unit(rng), 0,
            9'000'000 + index * 100 + static_cast<std::uint64_t>(c));
      }
      w.frames.push_back(std::move(wf));
    }
  }
  return w;
}

/// Descriptors of a set of frames, one vector per frame (vocabulary training input).
inline std::vector<std::vector<core::Descriptor>> descriptors_of(const std::vector<WorldFrame>& frames) {
  std::vector<std::vector<core::Descriptor>> out;
  for (const auto& f : frames) {
    out.emplace_back();
    for (const auto& x : f.frame.features) out.back().push_back(x.descriptor);
  }
  return out;
}

}  // namespace dvslam::place::testing
