#include <gtest/gtest.h>

#include <numbers>

#include "dvslam/core/pose2.hpp"
#include "dvslam/core/se3.hpp"

using namespace dvslam::core;
constexpr double kPi = std::numbers::pi;

TEST(WrapAngle, MapsIntoHalfOpenInterval) {
  EXPECT_DOUBLE_EQ(wrap_angle(0.0), 0.0);
  EXPECT_DOUBLE_EQ(wrap_angle(kPi), kPi);            // +π stays +π
  EXPECT_NEAR(wrap_angle(-kPi), kPi, 1e-12);         // −π maps to +π
  EXPECT_NEAR(wrap_angle(3 * kPi), kPi, 1e-12);
  EXPECT_NEAR(wrap_angle(kPi + 0.1), -kPi + 0.1, 1e-12);
  EXPECT_NEAR(wrap_angle(-kPi - 0.1), kPi - 0.1, 1e-12);
  EXPECT_NEAR(wrap_angle(100.0), std::remainder(100.0, 2 * kPi), 1e-9);
  for (double a = -20; a < 20; a += 0.37) {
    const double w = wrap_angle(a);
    EXPECT_GT(w, -kPi);
    EXPECT_LE(w, kPi);
    EXPECT_NEAR(std::cos(w), std::cos(a), 1e-9);
    EXPECT_NEAR(std::sin(w), std::sin(a), 1e-9);
  }
}

TEST(Pose2, ComposeInverseBetween) {
  const Pose2 a(1.0, 2.0, 0.5), b(-0.3, 0.7, -2.9);
  const Pose2 id = a * a.inverse();
  EXPECT_NEAR(id.x, 0, 1e-12);
  EXPECT_NEAR(id.y, 0, 1e-12);
  EXPECT_NEAR(id.theta, 0, 1e-12);
  const Pose2 rel = Pose2::between(a, b);
  const Pose2 back = a * rel;
  EXPECT_NEAR(back.x, b.x, 1e-12);
  EXPECT_NEAR(back.y, b.y, 1e-12);
  EXPECT_NEAR(wrap_angle(back.theta - b.theta), 0, 1e-12);
  // Composition wraps the heading.
  EXPECT_NEAR((Pose2(0, 0, 3.0) * Pose2(0, 0, 1.0)).theta, wrap_angle(4.0), 1e-12);
}

TEST(Se3, PlanarEmbeddingRoundTrips) {
  const Pose2 r(3.0, -1.0, 2.5);
  const Pose2 back = to_pose2(to_isometry(r));
  EXPECT_NEAR(back.x, r.x, 1e-12);
  EXPECT_NEAR(back.y, r.y, 1e-12);
  EXPECT_NEAR(back.theta, r.theta, 1e-12);
  // The optical frame: camera z (forward) is robot x, camera x (right) is robot −y.
  const Eigen::Matrix3d R = R_B_C_forward();
  EXPECT_TRUE((R * Eigen::Vector3d::UnitZ()).isApprox(Eigen::Vector3d::UnitX()));
  EXPECT_TRUE((R * Eigen::Vector3d::UnitX()).isApprox(-Eigen::Vector3d::UnitY()));
  EXPECT_NEAR(R.determinant(), 1.0, 1e-12);
}
