// The front-end service's options and camera_info ⇄ calibration (its pairing and prediction logic is
// tested without DDS in tests/unit/runtime/test_frontend_session.cpp).
#include <gtest/gtest.h>

#include "dvslam/datasets/stereo_calibration.hpp"
#include "dvslam/feature_frontend/feature_frontend.hpp"
#include "dvslam/service/camera_info.hpp"
#include "test_support.hpp"

using namespace dvslam;

TEST(CameraInfo, RoundTripsARawStereoCalibration) {
  auto calib = datasets::load_stereo_calibration(test::data_path("euroc_v101_micro/mav0"));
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

TEST(FrontendService, OptionsRejectUnknownPriorsAndExtrinsicSources) {
  auto load = [](const std::string& yaml) {
    auto n = core::ConfigNode::from_string(yaml, "<test>");
    feature_frontend::Options o;
    o.load(n);
    n.finish();
    return o;
  };
  const auto o = load("T_B_L_from: camera\nmotion_prior: visual\npublish_visual_odom: false\nvisual: {min_points: 20}\n");
  EXPECT_EQ(o.T_B_L_from, feature_frontend::Options::MountingSource::kCamera);
  EXPECT_EQ(o.motion_prior, runtime::MotionPrior::kVisual);
  EXPECT_FALSE(o.publish_visual_odom);
  EXPECT_EQ(o.visual.min_points, 20u);
  EXPECT_THROW(load("motion_prior: gps\n"), core::ConfigError);
  EXPECT_THROW(load("T_B_L_from: tf\n"), core::ConfigError);
  // The mounting comes from the camera by default; the config form needs the numbers; the removed
  // world keys are refused by name (the front-end does not load worlds).
  EXPECT_EQ(load("{}").T_B_L_from, feature_frontend::Options::MountingSource::kCamera);
  EXPECT_NO_THROW(load("T_B_L_from: config\nT_B_L: [0, 0, 1, 0.1, -1, 0, 0, 0, 0, -1, 0, 0.3]\n"));
  for (const char* bad : {"T_B_L_from: config\n", "T_B_L_world: office_loop\n", "calibration: 'world:office_loop'\n"}) {
    try {
      load(bad);
      ADD_FAILURE() << bad << " was accepted";
    } catch (const core::ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find(bad[0] == 'c' ? "calibration" : "T_B_L"), std::string::npos) << e.what();
    }
  }
  EXPECT_THROW(load("visual: {min_points: 2}\n"), core::ConfigError);
}
