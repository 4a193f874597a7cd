#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "dvslam/sim/odometry.hpp"
#include "dvslam/sim/trajectory.hpp"
#include "dvslam/sim/world.hpp"

using namespace dvslam;
using sim::Trajectory;

namespace {

Trajectory square(double side = 10.0, double radius = 1.5, int laps = 2) {
  const std::vector<Eigen::Vector2d> corners{{0, 0}, {side, 0}, {side, side}, {0, side}};
  sim::TrajectoryOptions o;
  o.laps = laps;
  o.speed = 0.6;
  o.ramp_s = 2.0;
  return Trajectory(Trajectory::rounded_polygon(corners, radius), o);
}

}  // namespace

TEST(Trajectory, RoundedSquareIsClosedAnticlockwiseAndNearTheIdealLength) {
  const Trajectory t = square();
  // A rounded square: 4·side − 4·(2 − π/2)·R; the spline differs from the arcs only slightly.
  const double ideal = 40.0 - 4.0 * (2.0 - std::numbers::pi / 2.0) * 1.5;
  EXPECT_NEAR(t.lap_length(), ideal, 0.05 * ideal);
  EXPECT_GT(t.signed_area(), 0.0);
  EXPECT_NEAR(t.total_distance(), 2 * t.lap_length(), 1e-9);
  EXPECT_NEAR(t.duration_s(), t.total_distance() / 0.6 + 2.0, 1e-9);
  // Starts at the middle of the first edge heading +x, at rest.
  const auto s0 = t.state(0);
  EXPECT_NEAR(s0.pose.x, 5.0, 1e-9);
  EXPECT_NEAR(s0.pose.y, 0.0, 1e-9);
  EXPECT_NEAR(s0.pose.theta, 0.0, 1e-6);
  EXPECT_EQ(s0.v, 0.0);
  // Ends where it started, at rest, after two laps.
  const auto se = t.state(t.duration_ns());
  EXPECT_NEAR(se.pose.x, 5.0, 1e-6);
  EXPECT_NEAR(se.pose.y, 0.0, 1e-6);
  EXPECT_EQ(se.v, 0.0);
  EXPECT_EQ(se.lap, 1);
  EXPECT_EQ(t.state(core::from_seconds(10.0)).lap, 0);
}

TEST(Trajectory, VelocitiesAreTheDerivativesOfThePose) {
  const Trajectory t = square();
  const double h = 1e-4;
  for (double ts = 0.5; ts < t.duration_s() - 0.5; ts += 0.73) {
    const auto a = t.state(core::from_seconds(ts - h));
    const auto b = t.state(core::from_seconds(ts + h));
    const auto m = t.state(core::from_seconds(ts));
    const double v_num = std::hypot(b.pose.x - a.pose.x, b.pose.y - a.pose.y) / (2 * h);
    const double w_num = core::wrap_angle(b.pose.theta - a.pose.theta) / (2 * h);
    EXPECT_NEAR(m.v, v_num, 1e-4) << "t=" << ts;
    EXPECT_NEAR(m.w, w_num, 1e-4) << "t=" << ts;
    // Heading is the direction of motion.
    if (m.v > 0.05) {
      EXPECT_NEAR(core::wrap_angle(std::atan2(b.pose.y - a.pose.y, b.pose.x - a.pose.x) - m.pose.theta), 0.0, 1e-4);
    }
  }
}

TEST(Trajectory, IsSmoothCurvatureIsContinuous) {
  const Trajectory t = square();
  double prev_k = t.curvature_at(0.0), max_jump = 0, max_k = 0;
  const double ds = 0.005;
  for (double s = ds; s < t.lap_length(); s += ds) {
    const double k = t.curvature_at(s);
    max_jump = std::max(max_jump, std::abs(k - prev_k));
    max_k = std::max(max_k, std::abs(k));
    prev_k = k;
  }
  EXPECT_LT(max_jump, 0.02);          // 1/m per 5 mm: no curvature steps (C2 spline)
  EXPECT_LT(max_k, 1.0 / 0.8);        // turns no tighter than 0.8 m radius
  EXPECT_GT(max_k, 1.0 / 2.5);        // but it does turn at the corners
}

TEST(Trajectory, ArcLengthParameterIsAccurate) {
  const Trajectory t = square();
  // The distance between points 1 cm apart in arc length is 1 cm (to second order).
  for (double s = 0.0; s < t.lap_length(); s += 0.37) {
    EXPECT_NEAR((t.point_at(s + 0.01) - t.point_at(s)).norm(), 0.01, 2e-6) << "s=" << s;
  }
  EXPECT_NEAR((t.point_at(t.lap_length()) - t.point_at(0.0)).norm(), 0.0, 1e-9);
}

TEST(Trajectory, RejectsBadInput) {
  sim::TrajectoryOptions o;
  EXPECT_THROW(Trajectory({{0, 0}, {1, 0}}, o), std::invalid_argument);
  EXPECT_THROW(Trajectory({{0, 0}, {1, 0}, {1, 0}, {0, 1}}, o), std::invalid_argument);
  o.laps = 0;
  EXPECT_THROW(Trajectory({{0, 0}, {1, 0}, {0, 1}}, o), std::invalid_argument);
  EXPECT_THROW(Trajectory::rounded_polygon({{0, 0}, {2, 0}, {2, 2}, {0, 2}}, 1.5), std::invalid_argument);
}

TEST(Trajectory, BuiltinWorldRoutesMeetTheBrief) {
  for (const auto& name : sim::World::builtin_names()) {
    const auto w = sim::World::load(name);
    const Trajectory& t = w->trajectory();
    EXPECT_GE(t.laps(), 2) << name;
    EXPECT_GE(w->trajectory_clearance(), 0.5) << name;
    if (name == "office_loop") {
      EXPECT_GT(t.signed_area(), 0.0);  // anticlockwise
      EXPECT_GE(t.lap_duration_s(), 60.0);
      EXPECT_LE(t.lap_duration_s(), 90.0);
      EXPECT_GE(t.options().speed, 0.5);
      EXPECT_LE(t.options().speed, 0.7);
    }
  }
}

TEST(Trajectory, FrameTimesDoNotDrift) {
  const auto t = sim::frame_times(core::from_seconds(1.0), core::from_seconds(301.0), 3.0);
  ASSERT_EQ(t.size(), 901u);
  EXPECT_EQ(t.front(), core::from_seconds(1.0));
  EXPECT_EQ(t.back(), core::from_seconds(301.0));
  EXPECT_EQ(t[1] - t[0], 333'333'333);
  EXPECT_EQ(t[3] - t[0], 1'000'000'000);
  EXPECT_THROW(sim::frame_times(0, 10, 0.0), std::invalid_argument);
}
