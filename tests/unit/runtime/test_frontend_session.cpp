// The front-end's logic without DDS (runtime/frontend_session.hpp): the odometry history, frames
// lost in transit, the wait for the odometry, the prediction's choice, the stereo pairing (timeouts,
// overload, monocular) and the frame step on one pair (refusals, track ids).
#include <gtest/gtest.h>

#include <cmath>

#include "dvslam/runtime/frontend_session.hpp"
#include "test_support.hpp"

using namespace dvslam;

namespace {
constexpr core::TimeNs kMs = 1'000'000;

runtime::ArrivedImage image(core::TimeNs stamp, core::TimeNs arrived, int w = 8, int h = 8) {
  runtime::ArrivedImage a;
  a.image.header.stamp_ns = stamp;
  a.image.width = static_cast<std::uint32_t>(w);
  a.image.height = static_cast<std::uint32_t>(h);
  a.image.step = static_cast<std::uint32_t>(w);
  a.image.data.assign(static_cast<std::size_t>(w * h), 128);
  a.capture_wall_ns = stamp + 7;
  a.arrived_ns = arrived;
  return a;
}

/// A textured 160x120 image (random 6-px blocks), shifted left by `disparity` px (a right image).
runtime::ArrivedImage textured(core::TimeNs stamp, int disparity) {
  auto a = image(stamp, 0, 160, 120);
  for (int y = 0; y < 120; ++y)
    for (int x = 0; x < 160; ++x) {
      const auto bx = static_cast<std::uint64_t>((x + disparity) / 6), by = static_cast<std::uint64_t>(y / 6);
      a.image.data[static_cast<std::size_t>(y * 160 + x)] = static_cast<std::uint8_t>((bx * 2654435761u ^ by * 40503u) * 2246822519u >> 24);
    }
  return a;
}

runtime::PairingPolicy policy(bool mono = false) {
  runtime::PairingPolicy p;
  p.mono = mono;
  p.queue_depth = 2;
  p.pair_timeout_s = 1.0;
  p.motion_prior = runtime::MotionPrior::kAuto;
  p.max_odometry_wait_s = 0.1;
  return p;
}
}  // namespace

TEST(OdometryHistory, InterpolatesAndHandlesExactAndEdgeStamps) {
  runtime::OdometryHistory h(runtime::odometry_history_options(10));
  EXPECT_FALSE(h.at(0).has_value());
  h.add(0, {0, 0, 0});
  ASSERT_TRUE(h.at(0).has_value());  // a frame exactly at the first odometry stamp
  h.add(100, {1.0, 2.0, 3.1});
  h.add(200, {2.0, 2.0, -3.1});
  EXPECT_NEAR(h.at(50)->x, 0.5, 1e-12);
  EXPECT_NEAR(h.at(100)->y, 2.0, 1e-12);
  // Across ±π the heading is interpolated the short way.
  EXPECT_NEAR(std::abs(h.at(150)->theta), M_PI, 1e-9);
  EXPECT_FALSE(h.at(-1).has_value());
  EXPECT_TRUE(h.at(250).has_value());                // just past the newest: held
  EXPECT_FALSE(h.at(1'000'000'000).has_value());     // far past: unknown
  h.add(150, {9, 9, 9});                             // older than the newest: ignored
  EXPECT_EQ(h.size(), 3u);
}

TEST(StreamGapCounter, CountsFramesMissingFromAPeriodicStream) {
  runtime::StreamGapCounter g;
  const core::TimeNs T = 100'000'000;  // 10 Hz
  EXPECT_EQ(g.missing(0), 0u);
  EXPECT_EQ(g.missing(T), 0u);
  EXPECT_EQ(g.missing(2 * T), 0u);
  EXPECT_EQ(g.missing(5 * T), 2u);            // 3T and 4T lost
  EXPECT_EQ(g.missing(5 * T + T + T / 10), 0u);  // jitter is not a loss
  EXPECT_EQ(g.missing(4 * T), 0u);            // out of order: not counted
  EXPECT_EQ(g.missing(62 * T), 55u);          // a 5.5 s partition
  EXPECT_EQ(g.period_ns(), T);
  // The period is learned from the stream even if it starts with a loss.
  runtime::StreamGapCounter h;
  h.missing(0);
  EXPECT_EQ(h.missing(3 * T), 0u);  // nothing shorter seen yet
  EXPECT_EQ(h.missing(4 * T), 0u);
  EXPECT_EQ(h.missing(7 * T), 2u);
}

TEST(PairReady, WaitsForTheOdometryToCoverThePairButNotForever) {
  using runtime::pair_ready;
  const core::TimeNs stamp = 5'000'000'000, arrived = 1'000'000'000, ms = 1'000'000;
  // Odometry behind the pair: wait (the prediction would hold a stale sample) ...
  EXPECT_FALSE(pair_ready(1, 2, stamp, arrived, stamp - 30 * ms, arrived + 10 * ms, 0.1));
  EXPECT_FALSE(pair_ready(1, 2, stamp, arrived, std::nullopt, arrived + 99 * ms, 0.1));
  // ... until a sample covers it, or max_wait_s has passed since the pair completed.
  EXPECT_TRUE(pair_ready(1, 2, stamp, arrived, stamp, arrived + 10 * ms, 0.1));
  EXPECT_TRUE(pair_ready(1, 2, stamp, arrived, stamp + 5 * ms, arrived + 10 * ms, 0.1));
  EXPECT_TRUE(pair_ready(1, 2, stamp, arrived, stamp - 30 * ms, arrived + 100 * ms, 0.1));
  EXPECT_TRUE(pair_ready(1, 2, stamp, arrived, std::nullopt, arrived + 100 * ms, 0.1));
  // An overflowing queue never waits; max_wait_s 0 is the old behaviour (no wait).
  EXPECT_TRUE(pair_ready(3, 2, stamp, arrived, std::nullopt, arrived, 0.1));
  EXPECT_TRUE(pair_ready(1, 2, stamp, arrived, std::nullopt, arrived, 0.0));
}

TEST(FrontendService, MotionPriorFollowsTheOdometryWhereItCovers) {
  using runtime::choose_prior;
  using runtime::PriorChoice;
  // auto: odometry when it covers the pair, else the front-end's own prior (not for the very first pair).
  EXPECT_EQ(choose_prior(runtime::MotionPrior::kAuto, true, false), PriorChoice::kOdometry);
  EXPECT_EQ(choose_prior(runtime::MotionPrior::kAuto, false, false), PriorChoice::kPredicted);
  EXPECT_EQ(choose_prior(runtime::MotionPrior::kAuto, false, true), PriorChoice::kIdentity);
  // odometry: the old behaviour (identity without it); visual: always its own.
  EXPECT_EQ(choose_prior(runtime::MotionPrior::kOdometry, false, false), PriorChoice::kIdentity);
  EXPECT_EQ(choose_prior(runtime::MotionPrior::kOdometry, true, false), PriorChoice::kOdometry);
  EXPECT_EQ(choose_prior(runtime::MotionPrior::kVisual, true, false), PriorChoice::kPredicted);
  // A camera without wheel odometry never waits for it (auto before any sample or in a dropout, visual
  // always); odometry mode always does.
  using runtime::waits_for_odometry;
  const core::TimeNs s = 1'000'000'000;
  EXPECT_FALSE(waits_for_odometry(runtime::MotionPrior::kAuto, std::nullopt, 10 * s));
  EXPECT_TRUE(waits_for_odometry(runtime::MotionPrior::kAuto, 10 * s - s / 10, 10 * s));  // 0.1 s behind: live, wait
  EXPECT_FALSE(waits_for_odometry(runtime::MotionPrior::kAuto, 9 * s, 10 * s));           // 1 s behind: a dropout
  EXPECT_FALSE(waits_for_odometry(runtime::MotionPrior::kVisual, 10 * s, 10 * s));
  EXPECT_TRUE(waits_for_odometry(runtime::MotionPrior::kOdometry, std::nullopt, 10 * s));
}

TEST(StereoPairer, PairsByStampAndDropsImagesWithoutPartner) {
  runtime::StereoPairer p(policy());
  EXPECT_EQ(p.add(true, image(100 * kMs, 0)), 0u);
  EXPECT_FALSE(p.take(std::nullopt, 0).pair) << "the right image has not come";
  p.add(false, image(200 * kMs, 0));  // another stamp: no pair
  EXPECT_FALSE(p.ready(std::nullopt, 500 * kMs));
  EXPECT_EQ(p.drop_unpaired(500 * kMs), 0u) << "within pair_timeout_s";
  EXPECT_EQ(p.drop_unpaired(1001 * kMs), 2u);
  EXPECT_EQ(p.waiting(), 0u);
  p.add(true, image(300 * kMs, 2000 * kMs));
  p.add(false, image(300 * kMs, 2010 * kMs));
  // No odometry yet (auto: a camera without wheel odometry does not wait for it).
  auto t = p.take(std::nullopt, 2010 * kMs);
  ASSERT_TRUE(t.pair);
  EXPECT_EQ(t.pair->first.image.header.stamp_ns, 300 * kMs);
  EXPECT_EQ(t.pair->second.image.header.stamp_ns, 300 * kMs);
  EXPECT_EQ(t.pair->first.capture_wall_ns, 300 * kMs + 7);
  EXPECT_EQ(p.waiting(), 0u);
}

TEST(StereoPairer, WaitsForLiveOdometryThenDropsTheOverload) {
  runtime::StereoPairer p(policy());
  p.add(true, image(1000 * kMs, 0));
  p.add(false, image(1000 * kMs, 0));
  // Live odometry 50 ms behind the pair: it waits up to max_odometry_wait_s for a sample that covers it.
  EXPECT_FALSE(p.take(950 * kMs, 50 * kMs).pair);
  EXPECT_TRUE(p.ready(1000 * kMs, 50 * kMs));
  EXPECT_TRUE(p.ready(950 * kMs, 100 * kMs));
  // Three more complete pairs while waiting: the queue (depth 2) overflows, the oldest ones go.
  for (core::TimeNs s : {1100, 1200, 1300}) {
    p.add(true, image(s * kMs, 60 * kMs));
    p.add(false, image(s * kMs, 60 * kMs));
  }
  auto t = p.take(950 * kMs, 60 * kMs);
  ASSERT_TRUE(t.pair) << "an overflowing queue never waits";
  EXPECT_EQ(t.overload, 2u);
  EXPECT_EQ(t.pair->first.image.header.stamp_ns, 1200 * kMs);
  EXPECT_EQ(p.waiting(), 2u) << "the pair at 1.3 s stays";
}

TEST(StereoPairer, MonocularLeftImagesCompleteTheirPairAndLossesAreCounted) {
  runtime::StereoPairer p(policy(/*mono=*/true));
  EXPECT_EQ(p.add(true, image(0, 0)), 0u);
  auto t = p.take(std::nullopt, 0);
  ASSERT_TRUE(t.pair);
  EXPECT_TRUE(t.pair->second.image.data.empty());
  p.add(true, image(100 * kMs, 0));
  p.take(std::nullopt, 0);
  EXPECT_EQ(p.add(true, image(400 * kMs, 0)), 2u) << "the left images at 0.2 and 0.3 s never came";
  // Images older than the pair taken can never be completed: forgotten.
  runtime::StereoPairer q(policy());
  q.add(false, image(50 * kMs, 0));
  q.add(true, image(100 * kMs, 0));
  q.add(false, image(100 * kMs, 0));
  ASSERT_TRUE(q.take(std::nullopt, 0).pair);
  EXPECT_EQ(q.waiting(), 0u);
}

TEST(PairProcessor, RefusesUnreadableAndOutOfOrderPairsAndOffsetsTrackIds) {
  vision::StereoCalibration c;
  c.left.width = c.right.width = 160;
  c.left.height = c.right.height = 120;
  c.left.fx = c.left.fy = c.right.fx = c.right.fy = 100;
  c.left.cx = c.right.cx = 80;
  c.left.cy = c.right.cy = 60;
  c.T_R_L = core::Isometry3::Identity();
  c.T_R_L.translation() = Eigen::Vector3d(-0.1, 0, 0);
  c.rectified = true;
  vision::StereoFrontend fe(vision::StereoFrontendOptions{}, c);
  runtime::PairProcessor proc(fe, runtime::MotionPrior::kOdometry, /*mono=*/false, 1000);
  runtime::OdometryHistory odom(runtime::odometry_history_options(10));
  core::ServiceCounters counters;
  auto l = textured(100 * kMs, 0), r = textured(100 * kMs, 4);
  auto f = proc.process(l, r, odom, counters);
  ASSERT_TRUE(f) << f.error().detail;
  EXPECT_EQ(f->header.stamp_ns, 100 * kMs);
  EXPECT_EQ(f->capture_wall_ns, 100 * kMs + 7);
  EXPECT_GT(f->processed_wall_ns, 0);
  EXPECT_EQ(counters.get("odometry_late"), 0u) << "no odometry at all is not late odometry";
  ASSERT_FALSE(f->features.empty()) << "a textured pair has features";
  for (const auto& feat : f->features)
    if (feat.track_id != 0) {
      EXPECT_GT(feat.track_id, 1000u) << "offset by id_base";
    }
  // The same stamp again: out of order.
  EXPECT_FALSE(proc.process(l, r, odom, counters));
  EXPECT_EQ(counters.get("rejected.out_of_order"), 1u);
  // A right image of another size than its left: refused with the image's error, nothing lost.
  auto l2 = textured(200 * kMs, 0), bad = textured(200 * kMs, 4);
  bad.image.data.resize(10);
  const auto e = proc.process(l2, bad, odom, counters);
  ASSERT_FALSE(e);
  EXPECT_EQ(counters.get("rejected"), 2u);
  // The next good pair is processed; without odometry (odometry mode) its prediction is identity.
  auto g = proc.process(textured(300 * kMs, 0), textured(300 * kMs, 4), odom, counters);
  ASSERT_TRUE(g) << g.error().detail;
  EXPECT_EQ(counters.get("no_odometry_prediction"), 1u);
}
