// The one pose history (core::PoseHistory): interpolation (θ the short way), each option of the
// policies its users state — hold ahead (the live front-end), the nearest sample within a tolerance
// (the ground-truth start), capacity / keep_s, θ wrapped, non-finite samples — and the relative motion.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "dvslam/core/pose_history.hpp"

using namespace dvslam;

namespace {
constexpr core::TimeNs kMs = 1'000'000;
}

TEST(PoseHistory, InterpolatesInsideAndNothingOutsideByDefault) {
  core::PoseHistory h;
  EXPECT_FALSE(h.at(0));
  EXPECT_TRUE(h.add(100 * kMs, {0, 0, 3.0}));
  EXPECT_TRUE(h.add(200 * kMs, {1, 2, -3.0}));  // across ±π
  EXPECT_FALSE(h.add(150 * kMs, {9, 9, 9})) << "not newer: ignored";
  EXPECT_EQ(h.size(), 2u);
  const auto mid = h.at(150 * kMs);
  ASSERT_TRUE(mid);
  EXPECT_DOUBLE_EQ(mid->x, 0.5);
  EXPECT_DOUBLE_EQ(mid->y, 1.0);
  EXPECT_NEAR(mid->theta, 3.0 + (2 * M_PI - 6.0) / 2, 1e-12) << "the short way, not through 0";
  EXPECT_GT(mid->theta, M_PI - 0.2);
  EXPECT_EQ(h.at(100 * kMs)->theta, 3.0) << "exact stamps are the samples";
  EXPECT_FALSE(h.at(99 * kMs));
  EXPECT_FALSE(h.at(201 * kMs));
  EXPECT_EQ(*h.newest(), 200 * kMs);
  EXPECT_EQ(*h.oldest(), 100 * kMs);
}

TEST(PoseHistory, EachUserStatesItsPolicy) {
  core::PoseHistoryOptions live;
  live.hold_ahead_s = 0.2;
  live.keep_s = 1.0;
  core::PoseHistory f(live);
  f.add(0, {0, 0, 0});
  f.add(500 * kMs, {1, 0, 0});
  f.add(1200 * kMs, {2, 0, 0});
  EXPECT_EQ(f.size(), 2u) << "keep_s: the sample 1.2 s old is gone";
  EXPECT_EQ(f.at(1400 * kMs)->x, 2.0) << "held 0.2 s past the newest";
  EXPECT_FALSE(f.at(1401 * kMs));
  EXPECT_FALSE(f.at(499 * kMs)) << "no hold before the oldest";

  core::PoseHistoryOptions gt;
  gt.nearest_ns = 60 * kMs;
  gt.capacity = 3;
  gt.wrap_heading = true;
  core::PoseHistory g(gt);
  for (int i = 0; i < 5; ++i) g.add(i * 100 * kMs, {double(i), 0, 3.1 + 0.05 * i});
  EXPECT_EQ(g.size(), 3u);
  EXPECT_EQ(g.at(140 * kMs)->x, 2.0) << "the nearest (oldest kept: 200 ms) within 60 ms";
  EXPECT_FALSE(g.at(139 * kMs));
  EXPECT_EQ(g.at(460 * kMs)->x, 4.0);
  const double th = g.at(350 * kMs)->theta;
  EXPECT_LE(th, M_PI);
  EXPECT_NEAR(th, 3.1 + 0.175 - 2 * M_PI, 1e-12) << "wrapped to (-π, π]";

  core::PoseHistoryOptions strict;
  strict.reject_nonfinite = true;
  core::PoseHistory s(strict);
  EXPECT_FALSE(s.add(0, {std::numeric_limits<double>::quiet_NaN(), 0, 0}));
  EXPECT_TRUE(s.empty());
}

TEST(PoseHistory, RelativeMotionIsTheLaterPoseInTheEarlierRobotFrame) {
  core::PoseHistory h;
  h.add(0, {1, 1, M_PI / 2});
  h.add(100 * kMs, {1, 2, M_PI / 2});  // 1 m forward, facing +y
  const auto T = h.relative(0, 100 * kMs);
  ASSERT_TRUE(T);
  EXPECT_NEAR(T->translation().x(), 1.0, 1e-12);
  EXPECT_NEAR(T->translation().y(), 0.0, 1e-12);
  EXPECT_FALSE(h.relative(0, 101 * kMs));
}
