// Localization in a saved map (localization/localizer.hpp): relocalization without an initial pose,
// tracking with the map fixed, the tracking status and a kidnap.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

#include "dvslam/core/se3.hpp"
#include "dvslam/estimation/inverse_depth_model.hpp"
#include "dvslam/localization/localizer.hpp"
#include "room_scenario.hpp"

using namespace dvslam;
using namespace dvslam::localization;

using test::Room;
using test::random_descriptor;

namespace {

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
