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

}  // namespace
}  // namespace dvslam::estimator
