// The estimator service's start at the ground truth (GroundTruthStart): anchor and interpolation.
#include <gtest/gtest.h>

#include <cmath>

#include "dvslam/estimator/estimator.hpp"

namespace dvslam::estimator {
namespace {

core::Odometry odom_at(core::TimeNs t) {
  core::Odometry o;
  o.header.stamp_ns = t;
  return o;
}

TEST(GroundTruthStart, InterpolatesBetweenSamplesAndWrapsTheHeading) {
  GroundTruthStart g;
  g.add_ground_truth(1'000'000'000, {0.0, 0.0, 3.1});
  g.add_ground_truth(1'100'000'000, {1.0, 2.0, -3.1});  // crosses ±π
  auto p = g.at(1'050'000'000);
  ASSERT_TRUE(p);
  EXPECT_NEAR(p->x, 0.5, 1e-12);
  EXPECT_NEAR(p->y, 1.0, 1e-12);
  EXPECT_NEAR(std::abs(p->theta), M_PI, 1e-9);  // halfway through the short way round, not 0
  EXPECT_TRUE(g.at(1'100'000'000));
  EXPECT_TRUE(g.at(1'150'000'000));   // nearest within 60 ms
  EXPECT_FALSE(g.at(1'200'000'000));  // beyond the history
  EXPECT_FALSE(g.at(500'000'000));
}

TEST(GroundTruthStart, AnchorIsTheFirstOdometrySampleTheHistoryCovers) {
  GroundTruthStart g;
  std::deque<core::Odometry> odo;
  for (int i = 0; i < 300; ++i) odo.push_back(odom_at(i * 10'000'000LL));  // 0 .. 2.99 s at 100 Hz
  EXPECT_FALSE(g.anchor(odo));  // no ground truth yet
  g.add_ground_truth(2'000'000'000, {5, 1, 0});
  g.add_ground_truth(2'100'000'000, {5.06, 1, 0});
  auto i = g.anchor(odo);
  ASSERT_TRUE(i);
  // 60 ms before the first ground truth is the earliest stamp within tolerance.
  EXPECT_EQ(odo[*i].header.stamp_ns, 1'940'000'000);
  g.add_ground_truth(1'000'000'000, {0, 0, 0});  // out of order: ignored
  EXPECT_EQ(*g.anchor(odo), *i);
}

TEST(ResumeGuard, OdometryContinuingTheCheckpointKeepsIt) {
  ResumeGuard g(10'000'000'000);  // cursor at 10 s
  EXPECT_TRUE(g.active());
  EXPECT_FALSE(g.stale(12'500'000'000, 0));  // after a 2.5 s outage: the same stream
  EXPECT_FALSE(g.active());
  for (int i = 0; i < 100; ++i) EXPECT_FALSE(g.stale(100'000'000, i * 1'000'000'000LL));  // decided: never re-judged
}

TEST(ResumeGuard, AStreamThatRestartedBehindTheCheckpointIsStale) {
  ResumeGuard g(500'000'000'000, 50);  // a checkpoint at 500 s; the drivers restarted at 0
  bool stale = false;
  int n = 0;
  // 100 Hz odometry received as it is sampled: stale after 50 samples and 3 s of the caller's clock.
  for (; n < 1000 && !stale; ++n) stale = g.stale(n * 10'000'000LL, 7'000'000'000LL + n * 10'000'000LL);
  EXPECT_TRUE(stale);
  EXPECT_EQ(n, 301);
  // Late samples a little before the cursor (reordering within the tolerance) are not stale.
  ResumeGuard h(10'000'000'000, 3);
  EXPECT_FALSE(h.stale(9'000'000'000, 0));
  EXPECT_FALSE(h.active());
}

TEST(ResumeGuard, TheReplayOfTheWritersHistoryIsNotARestartedStream) {
  // A resumed estimator's replay reader gets 10 s of history at once: 1000 samples stamped 5-15 s,
  // all more than the tolerance behind the cursor at 20 s, within 50 ms; then the stream at the cursor
  // and beyond. The checkpoint is kept.
  ResumeGuard g(20'000'000'000, 50);
  for (int i = 0; i < 1000; ++i) EXPECT_FALSE(g.stale(5'000'000'000LL + i * 10'000'000LL, 5'000'000'000LL + i * 50'000LL));
  EXPECT_TRUE(g.active());
  EXPECT_FALSE(g.stale(20'010'000'000, 5'060'000'000));
  EXPECT_FALSE(g.active());
}

}  // namespace
}  // namespace dvslam::estimator
