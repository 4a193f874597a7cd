// Localization in a saved map (localization/localizer.hpp): relocalization without an initial pose,
// tracking with the map fixed, the tracking status and a kidnap.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

#include "dvslam/core/se3.hpp"
#include "dvslam/estimation/inverse_depth_model.hpp"
#include "dvslam/localization/localizer.hpp"

using namespace dvslam;
using namespace dvslam::localization;

namespace {

/// A room-sized rig: 640×480, f 400 px, baseline 0.12 m, camera 0.3 m above B, looking forward.
core::StereoRig rig() {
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

core::Descriptor random_descriptor(std::mt19937& rng) {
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

core::Descriptor perturbed(const core::Descriptor& d, float sigma, std::mt19937& rng) {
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
    const auto cam = rig();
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

double heading_error(double a, double b) { return std::abs(core::wrap_angle(a - b)); }

}  // namespace

TEST(Relocalize, FindsThePoseWithoutAnInitialGuessDespiteOutliers) {
  Room room;
  for (const core::Pose2 truth : {core::Pose2{5, 6, 0.3}, core::Pose2{15, 3, 2.5}, core::Pose2{10, 9, -2.0}}) {
    const auto frame = room.frame(truth, /*outliers=*/150);
    const auto r = relocalize(frame, *room.map);
    ASSERT_TRUE(r) << r.error().kind << ": " << r.error().detail;
    EXPECT_LT((r->pose.translation() - truth.translation()).norm(), 0.08) << r->pose.x << ", " << r->pose.y;
    EXPECT_LT(heading_error(r->pose.theta, truth.theta), 0.01);
    EXPECT_GE(r->inliers, 25u);
    EXPECT_GT(r->associations.size(), r->inliers / 2);
    for (const auto& [track, id] : r->associations) EXPECT_EQ(track, id) << "a wrong association";
    // The covariance contains the error (it is a 3-dof Gaussian claim).
    const Eigen::Vector3d e(r->pose.x - truth.x, r->pose.y - truth.y, core::wrap_angle(r->pose.theta - truth.theta));
    EXPECT_LT(e.dot(r->covariance.inverse() * e), 16.27) << "χ²(3) 99.9 %";
  }
}

TEST(Relocalize, AViewOfSomewhereElseIsNotVerified) {
  Room room, other(99);  // another room: other descriptors, other points
  const auto r = relocalize(other.frame({5, 6, 0.3}, 100), *room.map);
  ASSERT_FALSE(r);
  EXPECT_TRUE(r.error().kind == "too_few_matches" || r.error().kind == "not_verified") << r.error().kind;
  const auto none = relocalize(room.frame({5, 6, 0.3}), LocalizationMap({}));
  ASSERT_FALSE(none);
  EXPECT_EQ(none.error().kind, "no_map");
}

TEST(LocalizationMap, TakesPointLandmarksWithDescriptorsAndConvertsInverseDepth) {
  estimation::LandmarkEstimate a, b, c;
  a.id = 1;
  a.kind = estimation::LandmarkKind::kPoint3;
  a.mean = Eigen::Vector3d(1, 2, 0.5);
  a.covariance = Eigen::Matrix3d::Identity() * 1e-4;
  b = a;
  b.id = 2;  // no descriptor: cannot be matched
  c.id = 3;
  c.kind = estimation::LandmarkKind::kInverseDepth;
  c.mean.resize(6);
  c.mean << 0, 0, 0.3, 0, 0, 0.5;  // from (0, 0, 0.3), azimuth 0, elevation 0, 2 m
  c.covariance = estimation::MatX6::Identity(6, 6) * 1e-6;
  std::mt19937 rng(1);
  const auto m = LocalizationMap::from_landmarks({a, b, c}, {{1, random_descriptor(rng)}, {3, random_descriptor(rng)}});
  ASSERT_EQ(m.size(), 2u);
  EXPECT_FALSE(m.find(2));
  const auto i3 = m.find(3);
  ASSERT_TRUE(i3);
  EXPECT_NEAR((m.points()[*i3].p_W - *estimation::landmark_xyz(c)).norm(), 0.0, 1e-12);
  EXPECT_EQ(m.near({1, 2}, 0.1).size(), 1u);
  EXPECT_TRUE(m.near({5, 5}, 1.0).empty());
}

namespace {

/// A drive around the room's centre (r = 3 m, 0.5 m/s, 10 Hz) with odometry that drifts (1 % scale,
/// 0.5°/m heading).
struct Drive {
  static core::Pose2 truth(int k) {
    const double a = 0.5 * 0.1 * k / 3.0;
    return {10 + 3 * std::cos(a), 6 + 3 * std::sin(a), a + std::numbers::pi / 2};
  }
  static core::Pose2 odometry_increment(int k) {
    auto d = core::Pose2::between(truth(k - 1), truth(k));
    const double len = std::hypot(d.x, d.y);
    return {d.x * 1.01, d.y * 1.01, d.theta + 0.0087 * len};
  }
  static Eigen::Matrix3d Q() { return Eigen::Vector3d(0.01 * 0.01, 0.01 * 0.01, 0.005 * 0.005).asDiagonal(); }
};

}  // namespace

TEST(Localizer, RelocalizesFromNothingThenTracksInTheFixedMap) {
  Room room;
  Localizer loc(room.map);
  EXPECT_EQ(loc.state(), TrackingState::kInitializing);
  double se = 0, nees = 0;
  int n = 0;
  for (int k = 0; k <= 200; ++k) {
    const auto inc = k == 0 ? std::optional<core::Pose2>{} : Drive::odometry_increment(k);
    const auto step = loc.add_frame(room.frame(Drive::truth(k), 30), inc, Drive::Q());
    if (k == 0) {
      EXPECT_EQ(step.state, TrackingState::kRelocalized) << step.reason;
      EXPECT_TRUE(step.relocalized);
    } else {
      EXPECT_EQ(step.state, TrackingState::kTracking) << "frame " << k << ": " << step.reason;
    }
    ASSERT_TRUE(step.has_pose);
    const auto t = Drive::truth(k);
    se += (step.pose.translation() - t.translation()).squaredNorm();
    const Eigen::Vector3d e(step.pose.x - t.x, step.pose.y - t.y, core::wrap_angle(step.pose.theta - t.theta));
    nees += e.dot(step.covariance.inverse() * e);
    ++n;
    EXPECT_LT(heading_error(step.pose.theta, t.theta), 0.02) << "frame " << k;
  }
  EXPECT_LT(std::sqrt(se / n), 0.03) << "the odometry alone drifts by decimetres";
  // The reported covariance is not the filter's relative one (millimetres with ~100 landmarks in view:
  // NEES in the hundreds) but includes the map's own error: not overconfident.
  EXPECT_LT(nees / n / 3, 2.0);
}

TEST(Localizer, AKidnapIsReportedLostAndRelocalized) {
  Room room;
  Localizer loc(room.map);
  for (int k = 0; k <= 30; ++k)
    loc.add_frame(room.frame(Drive::truth(k)), k ? std::optional{Drive::odometry_increment(k)} : std::nullopt, Drive::Q());
  ASSERT_EQ(loc.state(), TrackingState::kTracking);
  // Carried to the other side of the room: the frames show another view, the wheels saw a normal step
  // (and the new view's features are new tracks).
  const core::Pose2 elsewhere{4, 3, -0.4};
  int lost_at = -1, relocalized_at = -1;
  for (int j = 1; j <= 20 && relocalized_at < 0; ++j) {
    const core::Pose2 t = elsewhere * core::Pose2{0.05 * j, 0, 0};
    const auto step = loc.add_frame(room.frame(t, 0, 5'000'000), core::Pose2{0.05, 0, 0}, Drive::Q());
    if (step.state == TrackingState::kLost && lost_at < 0) lost_at = j;
    if (step.state == TrackingState::kRelocalized) {
      relocalized_at = j;
      EXPECT_LT((step.pose.translation() - t.translation()).norm(), 0.05);
    }
  }
  ASSERT_GT(lost_at, 0) << "the kidnap went unnoticed";
  EXPECT_LE(lost_at, 4) << "lost within 0.4 s at 10 Hz";
  EXPECT_EQ(relocalized_at, lost_at + 1) << "relocalized at the first frame after it was lost";
}
