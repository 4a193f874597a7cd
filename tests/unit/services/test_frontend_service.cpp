// Pieces of the service wiring that are pure logic: the front-end's odometry history (interpolation
// at frame stamps, including the very first sample), camera_info ⇄ calibration.
#include <gtest/gtest.h>

#include "dvslam/feature_frontend/feature_frontend.hpp"
#include "dvslam/service/camera_info.hpp"
#include "test_support.hpp"

using namespace dvslam;

TEST(OdometryHistory, InterpolatesAndHandlesExactAndEdgeStamps) {
  feature_frontend::OdometryHistory h;
  EXPECT_FALSE(h.at(0).has_value());
  h.add(0, {0, 0, 0}, 10);
  ASSERT_TRUE(h.at(0).has_value());  // a frame exactly at the first odometry stamp
  h.add(100, {1.0, 2.0, 3.1}, 10);
  h.add(200, {2.0, 2.0, -3.1}, 10);
  EXPECT_NEAR(h.at(50)->x, 0.5, 1e-12);
  EXPECT_NEAR(h.at(100)->y, 2.0, 1e-12);
  // Across ±π the heading is interpolated the short way.
  EXPECT_NEAR(std::abs(h.at(150)->theta), M_PI, 1e-9);
  EXPECT_FALSE(h.at(-1).has_value());
  EXPECT_TRUE(h.at(250).has_value());                // just past the newest: held
  EXPECT_FALSE(h.at(1'000'000'000).has_value());     // far past: unknown
  h.add(150, {9, 9, 9}, 10);                         // older than the newest: ignored
  EXPECT_EQ(h.size(), 3u);
}

TEST(CameraInfo, RoundTripsARawStereoCalibration) {
  auto calib = vision::load_stereo_calibration(test::data_path("euroc_v101_micro/mav0"));
  ASSERT_TRUE(calib) << calib.error().detail;
  const auto [left, right] = service::camera_infos(*calib);
  EXPECT_EQ(left.width, 752u);
  EXPECT_LT(right.p[3], 0.0);  // −fx·baseline
  auto back = service::calibration_from_camera_infos(left, right, calib->T_B_L);
  ASSERT_TRUE(back) << back.error().detail;
  EXPECT_FALSE(back->rectified);
  EXPECT_NEAR(back->baseline(), calib->baseline(), 1e-9);
  EXPECT_TRUE(back->T_R_L.isApprox(calib->T_R_L, 1e-9));
  EXPECT_NEAR(back->left.distortion.k1, calib->left.distortion.k1, 1e-15);
  // Both rectify to the same rig.
  const vision::StereoRectifier a(*calib), b(*back);
  EXPECT_NEAR(a.rig().left.fx, b.rig().left.fx, 1e-6);
  EXPECT_NEAR(a.rig().baseline, b.rig().baseline, 1e-9);
  // A camera_info without a right projection is refused.
  auto broken = right;
  broken.p = {};
  EXPECT_FALSE(service::calibration_from_camera_infos(left, broken, calib->T_B_L));
}

TEST(StreamGapCounter, CountsFramesMissingFromAPeriodicStream) {
  feature_frontend::StreamGapCounter g;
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
  feature_frontend::StreamGapCounter h;
  h.missing(0);
  EXPECT_EQ(h.missing(3 * T), 0u);  // nothing shorter seen yet
  EXPECT_EQ(h.missing(4 * T), 0u);
  EXPECT_EQ(h.missing(7 * T), 2u);
}

TEST(PairReady, WaitsForTheOdometryToCoverThePairButNotForever) {
  using feature_frontend::pair_ready;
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

TEST(FrontendOptions, FeaturesTopicIsValidatedAndTheOdometryWaitBounded) {
  auto load = [](const std::string& yaml) {
    auto root = core::ConfigNode::from_string(yaml);
    feature_frontend::Options o;
    o.load(root);
    return o;
  };
  EXPECT_EQ(load("{}").features_topic, "rt/dvslam/features");
  EXPECT_EQ(load("{features_topic: rt/dvslam/ref/features}").features_topic, "rt/dvslam/ref/features");
  EXPECT_DOUBLE_EQ(load("{max_odometry_wait_s: 0.25}").max_odometry_wait_s, 0.25);
  for (const char* bad : {"{features_topic: dvslam/features}", "{features_topic: rt/}", "{features_topic: rt/a//b}",
                          "{features_topic: rt/a/b/}", "{features_topic: 'rt/a b'}", "{max_odometry_wait_s: -1}"})
    EXPECT_THROW(load(bad), core::ConfigError) << bad;
}

TEST(FrontendService, MotionPriorFollowsTheOdometryWhereItCovers) {
  using feature_frontend::choose_prior;
  using feature_frontend::PriorChoice;
  // auto: odometry when it covers the pair, else the front-end's own prior (not for the very first pair).
  EXPECT_EQ(choose_prior("auto", true, false), PriorChoice::kOdometry);
  EXPECT_EQ(choose_prior("auto", false, false), PriorChoice::kPredicted);
  EXPECT_EQ(choose_prior("auto", false, true), PriorChoice::kIdentity);
  // odometry: the old behaviour (identity without it); visual: always its own.
  EXPECT_EQ(choose_prior("odometry", false, false), PriorChoice::kIdentity);
  EXPECT_EQ(choose_prior("odometry", true, false), PriorChoice::kOdometry);
  EXPECT_EQ(choose_prior("visual", true, false), PriorChoice::kPredicted);
  // A camera without wheel odometry never waits for it (auto before any sample or in a dropout, visual
  // always); odometry mode always does.
  using feature_frontend::waits_for_odometry;
  const core::TimeNs s = 1'000'000'000;
  EXPECT_FALSE(waits_for_odometry("auto", std::nullopt, 10 * s));
  EXPECT_TRUE(waits_for_odometry("auto", 10 * s - s / 10, 10 * s));  // 0.1 s behind: live, wait
  EXPECT_FALSE(waits_for_odometry("auto", 9 * s, 10 * s));           // 1 s behind: a dropout
  EXPECT_FALSE(waits_for_odometry("visual", 10 * s, 10 * s));
  EXPECT_TRUE(waits_for_odometry("odometry", std::nullopt, 10 * s));
}

TEST(FrontendService, OptionsRejectUnknownPriorsAndExtrinsicSources) {
  auto load = [](const std::string& yaml) {
    auto n = core::ConfigNode::from_string(yaml, "<test>");
    feature_frontend::Options o;
    o.load(n);
    n.finish();
    return o;
  };
  const auto o = load("T_B_L_from: camera\nmotion_prior: visual\npublish_visual_odom: false\nvisual: {min_points: 20}\n");
  EXPECT_EQ(o.T_B_L_from, "camera");
  EXPECT_EQ(o.motion_prior, "visual");
  EXPECT_FALSE(o.publish_visual_odom);
  EXPECT_EQ(o.visual.min_points, 20u);
  EXPECT_THROW(load("motion_prior: gps\n"), core::ConfigError);
  EXPECT_THROW(load("T_B_L_from: tf\n"), core::ConfigError);
  EXPECT_THROW(load("visual: {min_points: 2}\n"), core::ConfigError);
}
