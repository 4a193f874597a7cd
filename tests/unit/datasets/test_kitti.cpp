#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <opencv2/features2d.hpp>
#include <opencv2/imgcodecs.hpp>

#include "dvslam/core/stats.hpp"
#include "dvslam/datasets/kitti.hpp"
#include "test_support.hpp"

using namespace dvslam;
namespace fs = std::filesystem;

TEST(Kitti, ReadsTheSnippetCalibrationPosesAndTimes) {
  auto c = datasets::read_kitti_calib(test::data_path("kitti_snippets/seq00_slambook2/calib_from_pyslam_KITTI00-02.txt"));
  ASSERT_TRUE(c) << c.error().detail;
  EXPECT_DOUBLE_EQ(c->camera.fx, 718.856);
  EXPECT_DOUBLE_EQ(c->camera.cx, 607.1928);
  EXPECT_DOUBLE_EQ(c->camera.cy, 185.2157);
  EXPECT_EQ(c->camera.width, 1241);
  EXPECT_EQ(c->camera.height, 376);
  EXPECT_NEAR(c->baseline, 386.1448 / 718.856, 1e-12);
  EXPECT_NEAR(c->P[1](0, 3), -386.1448, 1e-9);
  auto c6 = datasets::read_kitti_calib(test::data_path("kitti_snippets/seq06_pyslam/calib_from_pyslam_KITTI04-12.txt"));
  ASSERT_TRUE(c6) << c6.error().detail;
  EXPECT_NEAR(c6->baseline, 0.53715, 1e-4);

  auto poses = datasets::read_kitti_poses(test::data_path("kitti_snippets/poses/00_poses.txt"));
  ASSERT_TRUE(poses) << poses.error().detail;
  auto times = datasets::read_kitti_times(test::data_path("kitti_snippets/poses/00_times.txt"));
  ASSERT_TRUE(times) << times.error().detail;
  EXPECT_EQ(poses->size(), 4541u);
  EXPECT_EQ(times->size(), poses->size());
  EXPECT_EQ((*times)[1], 103735900);  // 1.037359e-01 s
  EXPECT_TRUE(poses->front().isApprox(core::Isometry3::Identity(), 1e-6));
  // Frame 1 of sequence 00 is ≈ 0.86 m ahead (z forward).
  EXPECT_NEAR((*poses)[1].translation().z(), 0.8586941, 1e-7);
  auto p6 = datasets::read_kitti_poses(test::data_path("kitti_snippets/poses/06_poses.txt"));
  ASSERT_TRUE(p6);
  EXPECT_EQ(p6->size(), 1101u);
}

TEST(Kitti, SnippetStereoPairIsRectified) {
  // The individual-image API: the snippets have non-KITTI names.
  auto L = datasets::load_gray_image(test::data_path("kitti_snippets/seq00_slambook2/left.png"));
  auto R = datasets::load_gray_image(test::data_path("kitti_snippets/seq00_slambook2/right.png"));
  ASSERT_TRUE(L && R);
  EXPECT_EQ(L->cols, 1241);
  EXPECT_EQ(L->rows, 376);
  auto colour = datasets::load_gray_image(test::data_path("kitti_snippets/seq06_pyslam/kitti06-12-color.png"));
  ASSERT_TRUE(colour);
  EXPECT_EQ(colour->type(), CV_8UC1);
  // Matches between a rectified pair lie on the same rows with positive disparity.
  auto orb = cv::ORB::create(1500);
  std::vector<cv::KeyPoint> kl, kr;
  cv::Mat dl, dr;
  orb->detectAndCompute(*L, cv::noArray(), kl, dl);
  orb->detectAndCompute(*R, cv::noArray(), kr, dr);
  cv::BFMatcher bf(cv::NORM_HAMMING, true);
  std::vector<cv::DMatch> m;
  bf.match(dl, dr, m);
  std::vector<double> dv, d;
  for (const auto& x : m) {
    if (x.distance > 40) continue;
    dv.push_back(std::abs(kl[x.queryIdx].pt.y - kr[x.trainIdx].pt.y));
    d.push_back(kl[x.queryIdx].pt.x - kr[x.trainIdx].pt.x);
  }
  ASSERT_GT(dv.size(), 200u);
  EXPECT_LT(core::median(dv), 1.0);
  EXPECT_GT(core::median(d), 0.0);
  EXPECT_FALSE(datasets::load_gray_image(test::data_path("kitti_snippets/no_such.png")));
}

TEST(Kitti, WriterAndSequenceRoundTrip) {
  const std::string dir = test::scratch_dir("kitti-rt");
  core::StereoRig rig;
  rig.left.width = 64;
  rig.left.height = 48;
  rig.left.fx = rig.left.fy = 50;
  rig.left.cx = 31.5;
  rig.left.cy = 23.5;
  rig.baseline = 0.12;
  rig.T_B_C.linear() = core::R_B_C_forward();
  rig.T_B_C.translation() = Eigen::Vector3d(0.1, 0.06, 0.5);
  auto w = datasets::KittiWriter::create(dir + "/00", rig);
  ASSERT_TRUE(w) << w.error().detail;
  std::vector<core::Isometry3> T_W_C;
  for (int k = 0; k < 4; ++k) {
    T_W_C.push_back(core::to_isometry(core::Pose2(1.0 + k, 2.0, 0.2 * k)) * rig.T_B_C);
    ASSERT_TRUE(w->add_stereo(500'000'000LL * k + 7, cv::Mat(48, 64, CV_8UC1, cv::Scalar(k)), cv::Mat(48, 64, CV_8UC1, cv::Scalar(k + 1)),
                              T_W_C.back()));
  }
  ASSERT_TRUE(w->finish());
  auto seq = datasets::KittiSequence::open(dir + "/00");
  ASSERT_TRUE(seq) << seq.error().detail;
  ASSERT_EQ(seq->size(), 4u);
  EXPECT_NEAR(seq->calib().baseline, 0.12, 1e-12);
  EXPECT_EQ(seq->calib().num_P, 4);
  EXPECT_TRUE(seq->calib().rig().T_B_C.isApprox(rig.T_B_C, 1e-9));
  for (std::size_t i = 0; i < 4; ++i) {
    EXPECT_EQ(seq->time(i), 500'000'000LL * static_cast<long long>(i) + 7);
    EXPECT_TRUE((T_W_C[0] * seq->pose(i)).isApprox(T_W_C[i], 1e-9)) << i;
  }
  auto p = seq->load_stereo(2);
  ASSERT_TRUE(p);
  EXPECT_EQ(p->second.at<std::uint8_t>(5, 5), 3);
  fs::remove_all(dir);
}

TEST(Kitti, CorruptFilesAreRejected) {
  const std::string dir = test::scratch_dir("kitti-bad");
  auto calib = [&](const std::string& text) {
    std::ofstream(dir + "/calib.txt") << text;
    return datasets::read_kitti_calib(dir + "/calib.txt");
  };
  EXPECT_EQ(calib("P0: 1 2 3\n").error().detail, dir + "/calib.txt:1: P0: expected 12 numbers");
  EXPECT_EQ(calib("P0: 700 0 600 0 0 700 180 0 0 0 1 0\n").error().kind, "calib");  // no P1
  EXPECT_EQ(calib("P0: 700 0 600 0 0 700 180 0 0 0 1 0\nP1: 700 0 600 300 0 700 180 0 0 0 1 0\n").error().kind, "calib");  // baseline < 0
  EXPECT_EQ(calib("fx=700 cx=600 cy=180\n").error().kind, "calib");  // no bf
  EXPECT_EQ(calib("fx=seven cx=600 cy=180 bf=300\n").error().kind, "parse");
  EXPECT_EQ(calib("Q9: 1 2 3 4 5 6 7 8 9 10 11 12\n").error().kind, "parse");
  auto poses = [&](const std::string& text) {
    std::ofstream(dir + "/p.txt") << text;
    return datasets::read_kitti_poses(dir + "/p.txt");
  };
  EXPECT_EQ(poses("1 0 0 0 0 1 0 0 0 0 1\n").error().kind, "parse");
  EXPECT_EQ(poses("2 0 0 0 0 1 0 0 0 0 1 0\n").error().detail, dir + "/p.txt:1: rotation is not orthonormal");
  EXPECT_EQ(poses("").error().kind, "empty");
  std::ofstream(dir + "/t.txt") << "0.1\n0.05\n";
  EXPECT_EQ(datasets::read_kitti_times(dir + "/t.txt").error().kind, "order");
  // A sequence folder without images, and times that do not cover the frames.
  EXPECT_EQ(datasets::KittiSequence::open(dir).error().kind, "layout");
  fs::create_directories(dir + "/s/image_0");
  fs::create_directories(dir + "/s/image_1");
  cv::imwrite(dir + "/s/image_0/000000.png", cv::Mat(8, 8, CV_8UC1, cv::Scalar(1)));
  cv::imwrite(dir + "/s/image_1/000000.png", cv::Mat(8, 8, CV_8UC1, cv::Scalar(1)));
  cv::imwrite(dir + "/s/image_0/000001.png", cv::Mat(8, 8, CV_8UC1, cv::Scalar(1)));
  cv::imwrite(dir + "/s/image_1/000001.png", cv::Mat(8, 8, CV_8UC1, cv::Scalar(1)));
  // A calibration of another camera: its principal point lies outside these 8x8 images.
  std::ofstream(dir + "/s/calib.txt") << "fx=700 cx=600 cy=180 bf=300\n";
  std::ofstream(dir + "/s/times.txt") << "0.0\n0.1\n";
  auto r = datasets::KittiSequence::open(dir + "/s");
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().kind, "calib");
  EXPECT_NE(r.error().detail.find("outside the 8x8 images"), std::string::npos) << r.error().detail;
  std::ofstream(dir + "/s/calib.txt") << "fx=700 cx=4 cy=4 bf=300\n";
  std::ofstream(dir + "/s/times.txt") << "0.0\n";
  r = datasets::KittiSequence::open(dir + "/s");
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().kind, "layout");
  std::ofstream(dir + "/s/times.txt") << "0.0\n0.1\n";
  r = datasets::KittiSequence::open(dir + "/s");
  ASSERT_TRUE(r) << r.error().detail;
  EXPECT_EQ(r->size(), 2u);
  EXPECT_EQ(r->calib().camera.width, 8);  // from the first image when the calibration has no size
  EXPECT_FALSE(r->has_poses());
  fs::remove_all(dir);
}
