#pragma once
// A synthetic room for the localization tests (localization/localizer.hpp, runtime/localization_session.hpp):
// 2400 wall points with their own descriptors, a map of them with 2 cm of error, and stereo feature
// frames of the room from any pose (pixel and descriptor noise, optional outliers).
#include <cmath>
#include <memory>
#include <random>
#include <vector>

#include "dvslam/core/se3.hpp"
#include "dvslam/localization/localizer.hpp"

namespace dvslam::test {

using localization::LocalizationMap;
using localization::MapPoint;

/// A room-sized rig: 640×480, f 400 px, baseline 0.12 m, camera 0.3 m above B, looking forward.
inline core::StereoRig room_rig() {
  core::StereoRig r;
  r.left.fx = r.left.fy = 400.0;
  r.left.cx = 320.0;
  r.left.cy = 240.0;
  r.left.width = 640;
  r.left.height = 480;
  r.baseline = 0.12;
  r.T_B_C = core::Isometry3::Identity();
  r.T_B_C.linear() = core::R_B_C_forward();
  r.T_B_C.translation() = Eigen::Vector3d(0, 0, 0.3);
  return r;
}

inline core::Descriptor random_descriptor(std::mt19937& rng) {
  std::normal_distribution<float> n(0, 1);
  core::Descriptor d;
  float s = 0;
  for (auto& x : d) {
    x = n(rng);
    s += x * x;
  }
  for (auto& x : d) x /= std::sqrt(s);
  return d;
}

inline core::Descriptor perturbed(const core::Descriptor& d, float sigma, std::mt19937& rng) {
  std::normal_distribution<float> n(0, sigma);
  core::Descriptor out;
  float s = 0;
  for (std::size_t i = 0; i < d.size(); ++i) {
    out[i] = d[i] + n(rng);
    s += out[i] * out[i];
  }
  for (auto& x : out) x /= std::sqrt(s);
  return out;
}

/// A 20 m × 12 m room: points on its four walls (0.1–2.5 m high), each with its own descriptor; the
/// map knows them with 2 cm of error (its covariance says so).
struct Room {
  explicit Room(std::uint32_t seed = 3) : rng(seed) {
    std::uniform_real_distribution<double> along(0, 1), h(0.1, 2.5);
    std::normal_distribution<double> err(0, 0.02);
    for (std::uint64_t id = 1; id <= 2400; ++id) {
      const double s = along(rng);
      Eigen::Vector3d p;
      switch (id % 4) {
        case 0: p = {s * 20, 0, h(rng)}; break;
        case 1: p = {s * 20, 12, h(rng)}; break;
        case 2: p = {0, s * 12, h(rng)}; break;
        default: p = {20, s * 12, h(rng)}; break;
      }
      truth.push_back(p);
      MapPoint m;
      m.id = id;
      m.p_W = p + Eigen::Vector3d(err(rng), err(rng), err(rng));
      m.cov_W = Eigen::Matrix3d::Identity() * 0.02 * 0.02;
      m.descriptor = random_descriptor(rng);
      points.push_back(m);
    }
    map = std::make_shared<LocalizationMap>(points);
  }

  /// The frame at true pose r: every wall point in view as a stereo feature (pixel noise 0.5 px,
  /// descriptor noise), its track id the landmark id + `track_base`; plus `outliers` features with
  /// random descriptors and points.
  core::FeatureFrame frame(const core::Pose2& r, int outliers = 0, std::uint64_t track_base = 0) {
    const auto cam = room_rig();
    core::FeatureFrame f;
    f.fx = cam.left.fx;
    f.fy = cam.left.fy;
    f.cx = cam.left.cx;
    f.cy = cam.left.cy;
    f.image_width = 640;
    f.image_height = 480;
    f.baseline = cam.baseline;
    f.T_B_C = cam.T_B_C;
    const core::Isometry3 T_W_C = core::to_isometry(r) * cam.T_B_C;
    std::normal_distribution<double> px(0, 0.5);
    for (std::size_t i = 0; i < truth.size(); ++i) {
      const Eigen::Vector3d p_C = T_W_C.inverse() * truth[i];
      if (p_C.z() < 0.5 || p_C.z() > 12) continue;
      const double u = cam.left.cx + cam.left.fx * p_C.x() / p_C.z() + px(rng);
      const double v = cam.left.cy + cam.left.fy * p_C.y() / p_C.z() + px(rng);
      const double d = cam.left.fx * cam.baseline / p_C.z() + px(rng);
      if (u < 0 || u >= 640 || v < 0 || v >= 480 || d < 1.0) continue;
      f.features.push_back(feature(cam, u, v, d, perturbed(points[i].descriptor, 0.05f, rng), points[i].id + track_base));
    }
    std::uniform_real_distribution<double> U(0, 640), V(0, 480), D(2, 30);
    for (int k = 0; k < outliers; ++k)
      f.features.push_back(feature(cam, U(rng), V(rng), D(rng), random_descriptor(rng), 1'000'000 + next_outlier++));
    return f;
  }

  static core::Feature feature(const core::StereoRig& cam, double u, double v, double d, const core::Descriptor& desc,
                               std::uint64_t track) {
    core::Feature ft;
    ft.u = static_cast<float>(u);
    ft.v = static_cast<float>(v);
    ft.disparity = static_cast<float>(d);
    ft.has_point = true;
    const double b = cam.baseline, Z = cam.left.fx * b / d, X = (u - cam.left.cx) * b / d, Y = (v - cam.left.cy) * b / d;
    Eigen::Matrix3d J;
    J << b / d, 0, -X / d, 0, b / d, -Y / d, 0, 0, -Z / d;
    Eigen::Matrix3d S;
    S << 1, 0, 1, 0, 1, 0, 1, 0, 2;
    const Eigen::Matrix3d R = cam.T_B_C.linear();
    ft.point_B = cam.T_B_C * Eigen::Vector3d(X, Y, Z);
    ft.cov_B = R * (J * (0.25 * S) * J.transpose()) * R.transpose();
    ft.descriptor = desc;
    ft.track_id = track;
    ft.track_length = 2;
    return ft;
  }

  std::mt19937 rng;
  std::vector<Eigen::Vector3d> truth;
  std::vector<MapPoint> points;
  std::shared_ptr<LocalizationMap> map;
  std::uint64_t next_outlier{0};
};

}  // namespace dvslam::test
