// The public datasets' stereo calibration readers (EuRoC sensor.yaml, KITTI pyslam and calib.txt) and
// the format dispatch, on the shared real data and corrupt files.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "dvslam/datasets/stereo_calibration.hpp"
#include "test_support.hpp"

using namespace dvslam;
using namespace dvslam::datasets;

namespace {

std::string euroc_dir() { return dvslam::test::data_path("euroc_v101_micro/mav0"); }
std::string kitti(const std::string& rel) { return dvslam::test::data_path("kitti_snippets/" + rel); }

void write(const std::string& path, const std::string& text) {
  std::ofstream o(path);
  o << text;
}

// KITTI odometry seq 00 calib.txt, P0 and P1 (the gray pair) in the standard format; the values are the
// ones the pyslam file in the shared data states (fx, cx, cy, bf = −P1(0,3)).
const char* kKittiCalib00 =
    "P0: 7.188560000000e+02 0.000000000000e+00 6.071928000000e+02 0.000000000000e+00 0.000000000000e+00 "
    "7.188560000000e+02 "
    "1.852157000000e+02 0.000000000000e+00 0.000000000000e+00 0.000000000000e+00 1.000000000000e+00 "
    "0.000000000000e+00\n"
    "P1: 7.188560000000e+02 0.000000000000e+00 6.071928000000e+02 -3.861448000000e+02 0.000000000000e+00 "
    "7.188560000000e+02 "
    "1.852157000000e+02 0.000000000000e+00 0.000000000000e+00 0.000000000000e+00 1.000000000000e+00 "
    "0.000000000000e+00\n";

}  // namespace

TEST(StereoCalibrationFiles, ReadsEurocSensorYaml) {
  auto c = read_euroc_stereo(euroc_dir());
  ASSERT_TRUE(c.ok()) << c.error().detail;
  EXPECT_FALSE(c->rectified);
  EXPECT_EQ(c->left.width, 752);
  EXPECT_EQ(c->left.height, 480);
  EXPECT_DOUBLE_EQ(c->left.fx, 458.654);
  EXPECT_DOUBLE_EQ(c->right.cx, 379.999);
  EXPECT_DOUBLE_EQ(c->left.distortion.k1, -0.28340811);
  EXPECT_DOUBLE_EQ(c->right.distortion.p2, -3.55590700e-05);
  // EuRoC's VI-sensor baseline is ≈ 11 cm, the right camera along +x of the left one (t_x < 0).
  EXPECT_NEAR(c->baseline(), 0.110, 0.002);
  EXPECT_LT(c->T_R_L.translation().x(), -0.10);
  EXPECT_NEAR(c->T_B_L.translation().y(), -0.064676986768, 1e-9);
  // The same when pointed at cam0/sensor.yaml.
  auto c2 = read_euroc_stereo(euroc_dir() + "/cam0/sensor.yaml");
  ASSERT_TRUE(c2.ok());
  EXPECT_TRUE(c2->T_R_L.isApprox(c->T_R_L, 1e-12));
  auto c3 = load_stereo_calibration(euroc_dir());
  ASSERT_TRUE(c3.ok());
}

TEST(StereoCalibrationFiles, ReadsKittiPyslamFiles) {
  auto a = read_kitti_pyslam(kitti("seq00_slambook2/calib_from_pyslam_KITTI00-02.txt"));
  ASSERT_TRUE(a.ok()) << a.error().detail;
  EXPECT_TRUE(a->rectified);
  EXPECT_EQ(a->left.width, 1241);
  EXPECT_EQ(a->left.height, 376);
  EXPECT_DOUBLE_EQ(a->left.fx, 718.856);
  EXPECT_NEAR(a->baseline(), 386.1448 / 718.856, 1e-12);
  auto b = load_stereo_calibration(kitti("seq06_pyslam/calib_from_pyslam_KITTI04-12.txt"));
  ASSERT_TRUE(b.ok()) << b.error().detail;
  EXPECT_EQ(b->left.width, 1226);
  EXPECT_NEAR(b->baseline(), 0.53715, 1e-4);
  EXPECT_TRUE(b->T_B_L.linear().isApprox(core::R_B_C_forward()));
}

TEST(StereoCalibrationFiles, ReadsStandardKittiCalibTxtConsistentWithPyslam) {
  const auto dir = dvslam::test::scratch_dir("kitti-calib");
  write(dir + "/calib.txt", kKittiCalib00);
  auto a = read_kitti_stereo_calib(dir + "/calib.txt", 1241, 376);
  ASSERT_TRUE(a.ok()) << a.error().detail;
  auto b = read_kitti_pyslam(kitti("seq00_slambook2/calib_from_pyslam_KITTI00-02.txt"));
  ASSERT_TRUE(b.ok());
  EXPECT_DOUBLE_EQ(a->left.fx, b->left.fx);
  EXPECT_DOUBLE_EQ(a->left.cy, b->left.cy);
  EXPECT_NEAR(a->baseline(), b->baseline(), 1e-12);
  EXPECT_TRUE(a->T_R_L.isApprox(b->T_R_L, 1e-12));
  // Needs the size; dispatch finds the format.
  EXPECT_FALSE(read_kitti_stereo_calib(dir + "/calib.txt", 0, 0).ok());
  EXPECT_TRUE(load_stereo_calibration(dir + "/calib.txt", 1241, 376).ok());
  // Corrupt: a short P1, a non-number, a missing P1.
  write(dir + "/short.txt", "P0: 1 0 0 0 0 1 0 0 0 0 1 0\nP1: 1 0 0\n");
  EXPECT_EQ(read_kitti_stereo_calib(dir + "/short.txt", 10, 10).error().kind, "bad_calibration");
  write(dir + "/nan.txt", "P0: 1 0 0 0 0 1 0 0 0 0 1 zero\n");
  EXPECT_EQ(read_kitti_stereo_calib(dir + "/nan.txt", 10, 10).error().kind, "bad_calibration");
  write(dir + "/p0only.txt", "P0: 700 0 600 0 0 700 180 0 0 0 1 0\n");
  EXPECT_NE(read_kitti_stereo_calib(dir + "/p0only.txt", 10, 10).error().detail.find("P1"), std::string::npos);
}

TEST(StereoCalibrationFiles, EurocFileWithABrokenTbsIsRejected) {
  const auto dir = dvslam::test::scratch_dir("calib-euroc-corrupt");
  std::filesystem::create_directories(dir + "/mav0/cam0");
  std::filesystem::create_directories(dir + "/mav0/cam1");
  write(dir + "/mav0/cam0/sensor.yaml",
        "%YAML:1.0\nresolution: [752, 480]\nintrinsics: [1, 1, 1, 1]\n"
        "distortion_coefficients: [0, 0, 0, 0]\nT_BS: {cols: 4, rows: 4, data: [1, 0, 0]}\n");
  std::filesystem::copy_file(euroc_dir() + "/cam1/sensor.yaml", dir + "/mav0/cam1/sensor.yaml",
                             std::filesystem::copy_options::overwrite_existing);
  auto e = read_euroc_stereo(dir + "/mav0");
  ASSERT_FALSE(e.ok());
  EXPECT_NE(e.error().detail.find("T_BS"), std::string::npos) << e.error().detail;
}
