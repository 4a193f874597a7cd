// KITTI raw layout: the 0005 drive excerpt (image_00/data, timestamps, calib_cam_to_cam, oxts), the
// OXTS-as-odometry conversion, and broken folders (missing image, corrupt files, wrong calibration).
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "dvslam/datasets/kitti.hpp"
#include "dvslam/datasets/kitti_raw.hpp"
#include "test_support.hpp"

using namespace dvslam;
namespace fs = std::filesystem;

TEST(KittiRaw, ParsesDateTimeStampsToTheNanosecond) {
  const auto a = datasets::parse_kitti_date_time("2011-09-26 13:04:32.351950336");
  const auto b = datasets::parse_kitti_date_time("2011-09-26 13:04:32.455323904");
  ASSERT_TRUE(a && b);
  EXPECT_EQ(*b - *a, 103373568);
  // 2011-09-26 is day 15243 of the Unix epoch.
  EXPECT_EQ(*datasets::parse_kitti_date_time("2011-09-26 00:00:00"), 15243LL * 86400 * 1'000'000'000);
  EXPECT_EQ(*datasets::parse_kitti_date_time("2011-09-26 00:00:00.5"), (15243LL * 86400) * 1'000'000'000 + 500'000'000);
  for (const char* bad : {"", "2011-09-26", "2011-13-01 00:00:00", "2011-09-26 25:00:00", "2011-09-26 00:00:00.",
                          "2011/09/26 00:00:00", "2011-09-26 00:00:00.1x"})
    EXPECT_FALSE(datasets::parse_kitti_date_time(bad)) << bad;
}

TEST(KittiRaw, OpensTheDriveWithItsCalibrationTimesOxtsAndGroundTruth) {
  auto s = datasets::KittiSequence::open(test::data_path("kitti_raw_0005_stereo"));
  ASSERT_TRUE(s) << s.error().detail;
  EXPECT_EQ(s->layout(), "raw");
  EXPECT_EQ(s->size(), 91u);
  EXPECT_TRUE(s->missing_frames().empty());
  EXPECT_EQ(s->calib().camera.width, 1242);
  EXPECT_EQ(s->calib().camera.height, 375);
  EXPECT_NEAR(s->calib().camera.fx, 721.5377, 1e-9);
  EXPECT_NEAR(s->calib().baseline, 387.5744 / 721.5377, 1e-9);
  EXPECT_EQ(s->time(0), 0);
  EXPECT_NEAR(core::to_seconds(s->time(1)), 0.1033736, 1e-6);
  EXPECT_TRUE(s->has_poses());
  EXPECT_TRUE(s->pose(0).isApprox(core::Isometry3::Identity(), 1e-6));
  auto pair = s->load_stereo(90);
  ASSERT_TRUE(pair) << pair.error().detail;
  EXPECT_EQ(pair->first.cols, 1242);
  // OXTS: one record a frame, on the images' clock (the unit logs 2.3 ms before image 0).
  ASSERT_EQ(s->oxts().size(), 91u);
  EXPECT_NEAR(core::to_seconds(s->oxts().front().t_ns), -0.00229037, 1e-7);
  EXPECT_NEAR(s->oxts().front().vf, 3.5147680214713, 1e-12);
  EXPECT_NEAR(s->oxts().front().wu, 0.14563031426063, 1e-12);
  EXPECT_NEAR(s->oxts().front().lat, 49.011212804408, 1e-12);
  // The OXTS/IMU frame (x forward, y left, z up) in the rectified left camera (z forward, y down).
  ASSERT_TRUE(s->T_C0_imu());
  const Eigen::Matrix3d R = s->T_C0_imu()->linear();
  EXPECT_GT(R(2, 0), 0.99);   // IMU x ≈ camera z
  EXPECT_LT(R(0, 1), -0.99);  // IMU y ≈ camera −x
  EXPECT_LT(R(1, 2), -0.99);  // IMU z ≈ camera −y
}

TEST(KittiRaw, OxtsOdometryAddsTheStatedErrorsDeterministically) {
  auto recs = datasets::read_kitti_oxts(test::data_path("kitti_raw_0005_stereo/oxts"), 0);
  ASSERT_TRUE(recs) << recs.error().detail;
  datasets::OxtsOdometryOptions exact{0, 0, 0, 0, 0, 1};
  const auto a = datasets::oxts_odometry(*recs, exact);
  ASSERT_EQ(a.size(), recs->size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].v, (*recs)[i].vf);
    EXPECT_EQ(a[i].w, (*recs)[i].wu);
  }
  datasets::OxtsOdometryOptions o;  // 2 % scale, 0.005 rad/s bias, white noise
  const auto b = datasets::oxts_odometry(*recs, o), c = datasets::oxts_odometry(*recs, o);
  double mean_dw = 0, mean_ratio = 0;
  for (std::size_t i = 0; i < b.size(); ++i) {
    EXPECT_EQ(b[i].v, c[i].v);  // seeded: the same samples twice
    mean_dw += (b[i].w - (*recs)[i].wu) / static_cast<double>(b.size());
    mean_ratio += b[i].v / (*recs)[i].vf / static_cast<double>(b.size());
  }
  EXPECT_NEAR(mean_dw, o.bias_w, 3 * o.sigma_w / std::sqrt(91.0));
  EXPECT_NEAR(mean_ratio, 1.0 + o.scale_v, 3 * o.sigma_v / 3.5 / std::sqrt(91.0));
}

namespace {
/// A minimal raw drive: two stereo pairs (8x8) with time stamps and a cam_to_cam calibration.
std::string make_drive(const std::string& dir) {
  fs::remove_all(dir);
  for (const char* cam : {"image_00", "image_01"}) {
    fs::create_directories(dir + "/" + cam + "/data");
    for (int i = 0; i < 3; ++i)
      cv::imwrite(dir + "/" + cam + "/data/" + cv::format("%010d.png", i), cv::Mat(8, 8, CV_8UC1, cv::Scalar(9)));
    std::ofstream(dir + "/" + cam + "/timestamps.txt")
        << "2011-09-26 13:04:32.351950336\n2011-09-26 13:04:32.455323904\n2011-09-26 13:04:32.558578688\n";
  }
  std::ofstream(dir + "/calib_cam_to_cam.txt") << "calib_time: 09-Jan-2012 13:57:47\n"
                                                  "S_rect_00: 8 8\n"
                                                  "P_rect_00: 700 0 4 0 0 700 4 0 0 0 1 0\n"
                                                  "P_rect_01: 700 0 4 -350 0 700 4 0 0 0 1 0\n";
  return dir;
}
}  // namespace

TEST(KittiRaw, BrokenFoldersGiveClearErrorsOrCountedSkips) {
  const std::string dir =
      make_drive(fs::temp_directory_path().string() + "/dvslam-test-kitti-raw-" + std::to_string(::getpid()));
  auto s = datasets::KittiSequence::open(dir);
  ASSERT_TRUE(s) << s.error().detail;
  EXPECT_EQ(s->size(), 3u);
  EXPECT_NEAR(s->calib().baseline, 0.5, 1e-12);
  EXPECT_NEAR(core::to_seconds(s->time(2)), 0.206628352, 1e-9);
  // A missing right image: the pair is skipped and listed.
  fs::remove(dir + "/image_01/data/0000000001.png");
  s = datasets::KittiSequence::open(dir);
  ASSERT_TRUE(s) << s.error().detail;
  EXPECT_EQ(s->size(), 2u);
  ASSERT_EQ(s->missing_frames().size(), 1u);
  EXPECT_EQ(s->missing_frames().front(), 1);
  // A corrupt PNG: the sequence opens, that frame's load fails with "io".
  std::ofstream(dir + "/image_00/data/0000000002.png") << "not a png";
  s = datasets::KittiSequence::open(dir);
  ASSERT_TRUE(s) << s.error().detail;
  EXPECT_EQ(s->load_stereo(1).error().kind, "io");
  // A calibration for other images: the size is named.
  std::ofstream(dir + "/calib_cam_to_cam.txt")
      << "S_rect_00: 1242 375\nP_rect_00: 700 0 4 0 0 700 4 0 0 0 1 0\nP_rect_01: 700 0 4 -350 0 700 4 0 0 0 1 0\n";
  auto r = datasets::KittiSequence::open(dir);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().kind, "calib");
  EXPECT_NE(r.error().detail.find("1242x375"), std::string::npos) << r.error().detail;
  // A calibration without P_rect_01.
  std::ofstream(dir + "/calib_cam_to_cam.txt") << "P_rect_00: 700 0 4 0 0 700 4 0 0 0 1 0\n";
  EXPECT_EQ(datasets::KittiSequence::open(dir).error().kind, "calib");
  // Corrupt time stamps.
  make_drive(dir);
  std::ofstream(dir + "/image_00/timestamps.txt") << "2011-09-26 13:04:32.35\nyesterday\n";
  EXPECT_EQ(datasets::KittiSequence::open(dir).error().kind, "parse");
  // OXTS: a record with 29 values, and a missing record.
  make_drive(dir);
  fs::create_directories(dir + "/oxts/data");
  std::ofstream(dir + "/oxts/timestamps.txt") << "2011-09-26 13:04:32.35\n2011-09-26 13:04:32.45\n";
  std::string rec;
  for (int k = 0; k < 29; ++k) rec += "1 ";
  std::ofstream(dir + "/oxts/data/0000000000.txt") << rec << "\n";
  auto o = datasets::read_kitti_oxts(dir + "/oxts", 0);
  ASSERT_FALSE(o);
  EXPECT_NE(o.error().detail.find("expected 30 values, got 29"), std::string::npos) << o.error().detail;
  std::ofstream(dir + "/oxts/data/0000000000.txt") << rec << "1\n";
  o = datasets::read_kitti_oxts(dir + "/oxts", 0);
  ASSERT_FALSE(o);
  EXPECT_EQ(o.error().kind, "layout");  // 0000000001.txt is missing
  fs::remove_all(dir);
}
