// The stereo front-end end to end on real EuRoC frames, its configuration and its input checks.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <set>

#include "dvslam/datasets/stereo_calibration.hpp"
#include "dvslam/vision/frontend.hpp"
#include "dvslam/vision/image.hpp"
#include "vision_test_util.hpp"

using namespace dvslam;
using namespace dvslam::vision;
using namespace dvslam::vision::testing;

namespace {
StereoCalibration euroc_calib() {
  auto c = datasets::read_euroc_stereo(dvslam::test::data_path("euroc_v101_micro/mav0"));
  EXPECT_TRUE(c.ok());
  return *c;
}
}  // namespace

TEST(StereoFrontend, EurocSequenceGivesPointsTracksAndFewDynamicLabels) {
  const StereoFrontendOptions defaults;  // named: GCC 12 warns falsely on a temporary holding strings
  StereoFrontend fe(defaults, euroc_calib());
  const int frames = 12;
  std::size_t dyn = 0, with_point_total = 0;
  for (int k = 0; k < frames; ++k) {
    const auto frame = fe.process(euroc_image(k, "cam0"), euroc_image(k, "cam1"), 1'000'000'000LL + k * 50'000'000LL);
    ASSERT_TRUE(frame.ok()) << frame.error().detail;
    EXPECT_EQ(frame->frame_index, static_cast<std::uint64_t>(k));
    EXPECT_EQ(frame->header.stamp_ns, 1'000'000'000LL + k * 50'000'000LL);
    EXPECT_EQ(frame->header.frame_id, "base_link");
    EXPECT_DOUBLE_EQ(frame->fx, fe.rig().left.fx);
    EXPECT_DOUBLE_EQ(frame->baseline, fe.rig().baseline);
    std::size_t with_point = 0, continued = 0;
    std::set<std::uint64_t> ids;
    for (const auto& f : frame->features) {
      EXPECT_TRUE(ids.insert(f.track_id).second);
      EXPECT_NEAR(f.ray_B.norm(), 1.0, 1e-9);
      if (f.has_point) {
        ++with_point;
        ASSERT_TRUE(f.point_B.allFinite());
        EXPECT_GT(f.disparity, 0.0f);
        EXPECT_TRUE(f.cov_B.isApprox(f.cov_B.transpose(), 1e-12));
        EXPECT_GT(f.cov_B.determinant(), 0.0);
        // The ray and the point agree (same left pixel).
        const Eigen::Vector3d p_C = fe.rig().T_B_C.inverse() * f.point_B;
        EXPECT_GT((fe.rig().T_B_C.linear() * p_C.normalized()).dot(f.ray_B), 0.9999);
        dyn += f.dynamic;
      }
      continued += f.track_length > 1;
    }
    with_point_total += with_point;
    EXPECT_GT(with_point, 250u) << "frame " << k;
    if (k >= 2) {
      EXPECT_GT(continued, frame->features.size() * 6 / 10) << "frame " << k;
    }
    const auto& t = fe.last_timings();
    EXPECT_GT(t.total_ms, 0.0);
    EXPECT_GE(t.total_ms + 1e-9, t.extract_ms + t.stereo_ms + t.tracking_ms);
  }
  // The scene is static: §8 must label (almost) nothing dynamic.
  std::printf("EuRoC front-end: %zu stereo points in %d frames, %zu labelled dynamic (%.2f %%)\n", with_point_total,
              frames, dyn, 100.0 * static_cast<double>(dyn) / static_cast<double>(with_point_total));
  EXPECT_LT(static_cast<double>(dyn), 0.03 * static_cast<double>(with_point_total));
}

TEST(StereoFrontend, RejectsBadInputWithoutCrashing) {
  const StereoFrontendOptions defaults;  // named: GCC 12 warns falsely on a temporary holding strings
  StereoFrontend fe(defaults, euroc_calib());
  const cv::Mat L = euroc_image(0, "cam0");
  EXPECT_EQ(fe.process(cv::Mat(), L, 0).error().kind, "bad_image");
  EXPECT_EQ(fe.process(L(cv::Rect(0, 0, 100, 100)), L(cv::Rect(0, 0, 100, 100)), 0).error().kind, "size_mismatch");
  core::Isometry3 nan = core::Isometry3::Identity();
  nan.translation().x() = std::nan("");
  EXPECT_EQ(fe.process(L, euroc_image(0, "cam1"), 0, nan).error().kind, "bad_motion");
  EXPECT_TRUE(fe.process(L, euroc_image(0, "cam1"), 0).ok());
}

TEST(StereoFrontend, OptionsFromYamlNamesUnknownKeys) {
  const auto dir = dvslam::test::scratch_dir("frontend-yaml");
  {
    std::ofstream o(dir + "/fe.yaml");
    o << "camera_id: front\nkeep_unmatched: false\nsurf:\n  max_features: 400\n  upright: true\nstereo:\n  "
         "row_band_px: 2.0\n"
         "triangulation:\n  pixel_sigma: 0.8\n  max_range: 25\ntracker:\n  search_radius_px: 15\nrectify:\n  alpha: "
         "0\n";
  }
  const auto o = StereoFrontendOptions::from_file(dir + "/fe.yaml");
  EXPECT_EQ(o.camera_id, "front");
  EXPECT_FALSE(o.keep_unmatched);
  EXPECT_EQ(o.surf.max_features, 400);
  EXPECT_EQ(o.stereo.row_band_px, 2.0);
  EXPECT_EQ(o.triangulation.pixel_sigma, 0.8);
  EXPECT_EQ(o.tracker.search_radius_px, 15);
  {
    std::ofstream o2(dir + "/bad.yaml");
    o2 << "surf:\n  octave: 3\n";
  }
  try {
    StereoFrontendOptions::from_file(dir + "/bad.yaml");
    FAIL() << "unknown key accepted";
  } catch (const core::ConfigError& e) {
    EXPECT_EQ(e.key(), "surf.octave");
  }
  // keep_unmatched = false publishes only features with a point.
  StereoFrontend fe(o, euroc_calib());
  auto frame = fe.process(euroc_image(0, "cam0"), euroc_image(0, "cam1"), 0);
  ASSERT_TRUE(frame.ok());
  ASSERT_FALSE(frame->features.empty());
  for (const auto& f : frame->features) EXPECT_TRUE(f.has_point);
  EXPECT_EQ(frame->camera_id, "front");
}

TEST(StereoFrontend, ExampleConfigListsEveryKeyAtItsDefault) {
  // tools/features/frontend.example.yaml documents the options: it must load (no unknown key) and
  // equal the compiled-in defaults.
  const auto o = StereoFrontendOptions::from_file(dvslam::test::source_dir() + "/tools/features/frontend.example.yaml");
  const StereoFrontendOptions d;
  EXPECT_EQ(o.surf.hessian_threshold, d.surf.hessian_threshold);
  EXPECT_EQ(o.surf.max_features, d.surf.max_features);
  EXPECT_EQ(o.surf.upright, d.surf.upright);
  EXPECT_EQ(o.surf.fine_layer, d.surf.fine_layer);
  EXPECT_EQ(o.surf.descriptor, d.surf.descriptor);
  EXPECT_EQ(o.surf.subpixel_descriptor, d.surf.subpixel_descriptor);
  EXPECT_EQ(o.surf.interpolation_moves, d.surf.interpolation_moves);
  EXPECT_EQ(o.surf.upsample, d.surf.upsample);
  // The front-end detects at the image's own size (its budget is for both images per frame), unlike
  // SurfOptions' default 1.5.
  EXPECT_EQ(d.surf.upsample, 1.0);
  EXPECT_GT(SurfOptions{}.upsample, 1.0);
  EXPECT_EQ(o.stereo.row_band_px, d.stereo.row_band_px);
  EXPECT_EQ(o.stereo.patch_radius, d.stereo.patch_radius);
  EXPECT_EQ(o.stereo.require_refinement, d.stereo.require_refinement);
  EXPECT_EQ(o.stereo.subpixel, d.stereo.subpixel);
  EXPECT_EQ(o.triangulation.pixel_sigma, d.triangulation.pixel_sigma);
  EXPECT_EQ(o.triangulation.max_range, d.triangulation.max_range);
  EXPECT_EQ(o.tracker.search_radius_px, d.tracker.search_radius_px);
  EXPECT_EQ(o.tracker.dynamic_chi2_gate, d.tracker.dynamic_chi2_gate);
  EXPECT_EQ(o.tracker.refined_motion_sigma_rad, d.tracker.refined_motion_sigma_rad);
  EXPECT_EQ(o.tracker.ego_min_inliers, d.tracker.ego_min_inliers);
  EXPECT_EQ(o.rectify.alpha, d.rectify.alpha);
  EXPECT_EQ(o.camera_id, d.camera_id);
}

TEST(ImageConversion, RoundTripAndBadMessages) {
  const cv::Mat g = euroc_image(0);
  core::Header h;
  h.stamp_ns = 42;
  auto im = to_image(g, h);
  ASSERT_TRUE(im.ok());
  EXPECT_EQ(im->encoding, "mono8");
  auto back = to_gray_mat(*im);
  ASSERT_TRUE(back.ok());
  EXPECT_EQ(cv::norm(*back, g, cv::NORM_INF), 0.0);
  core::Image bgr = *im;
  bgr.encoding = "bgr8";
  bgr.step = bgr.width * 3;
  bgr.data.assign(static_cast<std::size_t>(bgr.step) * bgr.height, 100);
  auto gb = to_gray_mat(bgr);
  ASSERT_TRUE(gb.ok());
  EXPECT_EQ(gb->at<std::uint8_t>(10, 10), 100);
  core::Image bad = *im;
  bad.encoding = "mono16";
  EXPECT_EQ(to_gray_mat(bad).error().kind, "bad_image");
  bad = *im;
  bad.data.resize(10);
  EXPECT_EQ(to_gray_mat(bad).error().kind, "bad_image");
  bad = *im;
  bad.step = 3;
  EXPECT_EQ(to_gray_mat(bad).error().kind, "bad_image");
  EXPECT_EQ(to_image(cv::Mat(), h).error().kind, "bad_image");
}
