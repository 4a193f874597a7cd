// Our calibration YAML (round trip + corrupt files) and rectification on real EuRoC data (the dataset
// readers: tests/unit/datasets/test_stereo_calibration.cpp).
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>

#include "dvslam/datasets/stereo_calibration.hpp"
#include "dvslam/vision/calibration.hpp"
#include "dvslam/vision/matching.hpp"
#include "dvslam/vision/surf.hpp"
#include "vision_test_util.hpp"

using namespace dvslam;
using namespace dvslam::vision;
using namespace dvslam::vision::testing;

namespace {

std::string euroc_dir() { return dvslam::test::data_path("euroc_v101_micro/mav0"); }

void write(const std::string& path, const std::string& text) {
  std::ofstream o(path);
  o << text;
}

std::string read(const std::string& path) {
  std::ifstream i(path);
  std::stringstream s;
  s << i.rdbuf();
  return s.str();
}

}  // namespace

TEST(Calibration, OwnYamlRoundTrip) {
  auto c = datasets::read_euroc_stereo(euroc_dir());
  ASSERT_TRUE(c.ok());
  const auto dir = dvslam::test::scratch_dir("calib-yaml");
  const std::string path = dir + "/rig.yaml";
  ASSERT_TRUE(write_stereo_yaml(*c, path).ok());
  auto r = read_stereo_yaml(path);
  ASSERT_TRUE(r.ok()) << r.error().detail;
  EXPECT_EQ(r->left.width, c->left.width);
  EXPECT_EQ(r->rectified, c->rectified);
  EXPECT_DOUBLE_EQ(r->left.fx, c->left.fx);
  EXPECT_DOUBLE_EQ(r->right.distortion.k2, c->right.distortion.k2);
  EXPECT_TRUE(r->T_R_L.isApprox(c->T_R_L, 1e-12));
  EXPECT_TRUE(r->T_B_L.isApprox(c->T_B_L, 1e-12));
  auto d = datasets::load_stereo_calibration(path);
  ASSERT_TRUE(d.ok());
  // And a rectified one.
  auto k = datasets::read_kitti_pyslam(kitti("seq06_pyslam/calib_from_pyslam_KITTI04-12.txt"));
  ASSERT_TRUE(write_stereo_yaml(*k, dir + "/kitti.yaml").ok());
  auto k2 = read_stereo_yaml(dir + "/kitti.yaml");
  ASSERT_TRUE(k2.ok());
  EXPECT_TRUE(k2->rectified);
  EXPECT_NEAR(k2->baseline(), k->baseline(), 1e-14);
}

TEST(Calibration, OwnYamlCorruptFilesAreRejectedWithTheKey) {
  auto c = datasets::read_euroc_stereo(euroc_dir());
  ASSERT_TRUE(c.ok());
  const auto dir = dvslam::test::scratch_dir("calib-corrupt");
  ASSERT_TRUE(write_stereo_yaml(*c, dir + "/good.yaml").ok());
  const std::string good = read(dir + "/good.yaml");
  auto expect_error = [&](const std::string& name, const std::string& text, const std::string& needle) {
    write(dir + "/" + name, text);
    auto r = read_stereo_yaml(dir + "/" + name);
    ASSERT_FALSE(r.ok()) << name;
    EXPECT_EQ(r.error().kind, "bad_calibration") << name;
    EXPECT_NE(r.error().detail.find(needle), std::string::npos) << name << ": " << r.error().detail;
  };
  expect_error("truncated.yaml", good.substr(0, good.size() / 2), "");
  auto replace = [&](std::string s, const std::string& from, const std::string& to) {
    const auto p = s.find(from);
    EXPECT_NE(p, std::string::npos) << from;
    if (p != std::string::npos) s.replace(p, from.size(), to);
    return s;
  };
  expect_error("version.yaml", replace(good, "dvslam_stereo_calibration: 1", "dvslam_stereo_calibration: 7"),
               "dvslam_stereo_calibration");
  expect_error("unknown.yaml", good + "colour: blue\n", "colour");
  expect_error("nofx.yaml", replace(good, "{fx: ", "{fxx: "), "left.fx");
  expect_error("text.yaml", replace(good, "width: 752", "width: wide"), "width");
  expect_error("shortT.yaml", replace(good, "T_R_L: [", "T_R_L: [1, "), "T_R_L");
  expect_error("notrot.yaml",
               "dvslam_stereo_calibration: 1\nwidth: 10\nheight: 10\nleft: {fx: 5, fy: 5, cx: 5, cy: 5}\n"
               "right: {fx: 5, fy: 5, cx: 5, cy: 5}\nT_R_L: [2, 0, 0, -0.1, 0, 1, 0, 0, 0, 0, 1, 0]\n",
               "rotation");
  expect_error("zerobase.yaml",
               "dvslam_stereo_calibration: 1\nwidth: 10\nheight: 10\nleft: {fx: 5, fy: 5, cx: 5, cy: 5}\n"
               "right: {fx: 5, fy: 5, cx: 5, cy: 5}\nT_R_L: [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0]\n",
               "baseline");
  expect_error("negfocal.yaml", replace(good, "{fx: ", "{fx: -"), "focal");
  EXPECT_EQ(read_stereo_yaml(dir + "/does-not-exist.yaml").error().kind, "bad_calibration");
}

TEST(Rectification, GeometryOfTheRectifiedRigIsConsistent) {
  auto c = datasets::read_euroc_stereo(euroc_dir());
  ASSERT_TRUE(c.ok());
  const StereoRectifier rect(*c);
  const core::StereoRig& rig = rect.rig();
  EXPECT_FALSE(rect.is_identity());
  EXPECT_NEAR(rig.left.fx, rig.left.fy, 1e-9);
  EXPECT_NEAR(rig.baseline, c->baseline(), 1e-9);
  EXPECT_TRUE(rig.left.distortion.is_zero());
  Eigen::Matrix3d R1;
  for (int r = 0; r < 3; ++r)
    for (int k = 0; k < 3; ++k) R1(r, k) = rect.R1().at<double>(r, k);
  // Random points seen by both cameras: raw pixels (with distortion) → rectified pixels agree with the
  // rectified rig's projection, and the robot-frame position is preserved.
  std::mt19937 rng(21);
  std::uniform_real_distribution<double> ux(-1.0, 1.0), uz(1.5, 8.0);
  int tested = 0;
  for (int i = 0; i < 200; ++i) {
    const double z = uz(rng);
    const Eigen::Vector3d p_L(ux(rng) * z * 0.5, ux(rng) * z * 0.35, z);
    const Eigen::Vector3d p_R = c->T_R_L * p_L;
    const auto raw_l = c->left.project(p_L), raw_r = c->right.project(p_R);
    if (!raw_l || !raw_r || !c->left.in_image(*raw_l, 5) || !c->right.in_image(*raw_r, 5)) continue;
    const Eigen::Vector3d p_rect = R1 * p_L;
    const auto s = rig.project_stereo(p_rect);
    ASSERT_TRUE(s.has_value());
    const Eigen::Vector2d l = rect.rectify_left_point(*raw_l), r = rect.rectify_right_point(*raw_r);
    EXPECT_NEAR(l.x(), s->x(), 1e-3);
    EXPECT_NEAR(l.y(), s->y(), 1e-3);
    EXPECT_NEAR(r.x(), s->z(), 1e-3);
    EXPECT_NEAR(r.y(), s->y(), 1e-3);  // same row in both rectified images
    EXPECT_TRUE((rig.T_B_C * p_rect).isApprox(c->T_B_L * p_L, 1e-9));
    ++tested;
  }
  EXPECT_GT(tested, 100);
}

TEST(Rectification, RealEurocRowsAlignAfterRectification) {
  auto c = datasets::read_euroc_stereo(euroc_dir());
  ASSERT_TRUE(c.ok());
  const StereoRectifier rect(*c);
  const cv::Mat L = euroc_image(0, "cam0"), R = euroc_image(0, "cam1");
  cv::Mat Lr, Rr;
  ASSERT_TRUE(rect.rectify(L, R, Lr, Rr).ok());
  EXPECT_EQ(Lr.size(), L.size());
  auto row_errors = [](const cv::Mat& a, const cv::Mat& b) {
    Surf surf;
    auto fa = surf.detect_and_describe(a);
    auto fb = surf.detect_and_describe(b);
    MatchOptions o;
    o.ratio = 0.7;
    o.mutual = true;
    std::vector<double> dy;
    for (const auto& m : match_brute_force(*fa, *fb, o)) {
      const auto& ka = fa->keypoints[static_cast<std::size_t>(m.query)];
      const auto& kb = fb->keypoints[static_cast<std::size_t>(m.train)];
      if (ka.x - kb.x > 0 && std::fabs(ka.y - kb.y) < 20)
        dy.push_back(std::fabs(ka.y - kb.y));  // plausible matches only
    }
    std::sort(dy.begin(), dy.end());
    return dy;
  };
  const auto rect_dy = row_errors(Lr, Rr), raw_dy = row_errors(L, R);
  ASSERT_GT(rect_dy.size(), 150u);
  const double med_rect = rect_dy[rect_dy.size() / 2], med_raw = raw_dy[raw_dy.size() / 2];
  const double p90_rect = rect_dy[rect_dy.size() * 9 / 10];
  std::printf("EuRoC |v_L - v_R|: rectified median %.3f px (p90 %.3f, %zu matches), raw median %.3f px\n", med_rect,
              p90_rect, rect_dy.size(), med_raw);
  EXPECT_LT(med_rect, 0.4);
  EXPECT_LT(p90_rect, 1.5);
  EXPECT_GT(med_raw, 2 * med_rect);
  // Wrong sizes are errors, not crashes.
  cv::Mat small(10, 10, CV_8UC1);
  EXPECT_EQ(rect.rectify(small, small, Lr, Rr).error().kind, "size_mismatch");
}

TEST(Rectification, KittiIsTheIdentityAndBadCalibrationsThrow) {
  auto k = datasets::read_kitti_pyslam(kitti("seq06_pyslam/calib_from_pyslam_KITTI04-12.txt"));
  ASSERT_TRUE(k.ok());
  const StereoRectifier rect(*k);
  EXPECT_TRUE(rect.is_identity());
  EXPECT_DOUBLE_EQ(rect.rig().left.fx, 707.0912);
  EXPECT_NEAR(rect.rig().baseline, 379.8145 / 707.0912, 1e-12);
  const cv::Mat L = load_gray(kitti("seq06_pyslam/kitti06-12.png")),
                R = load_gray(kitti("seq06_pyslam/kitti06-12-R.png"));
  cv::Mat a, b;
  ASSERT_TRUE(rect.rectify(L, R, a, b).ok());
  EXPECT_EQ(a.data, L.data);
  StereoCalibration bad = *k;
  bad.T_R_L = core::Isometry3::Identity();
  EXPECT_THROW(StereoRectifier{bad}, std::invalid_argument);
  StereoCalibration vertical = *datasets::read_euroc_stereo(euroc_dir());
  vertical.T_R_L.translation() = Eigen::Vector3d(0, -0.11, 0);
  EXPECT_THROW(StereoRectifier{vertical}, std::invalid_argument);
}
