#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <opencv2/imgproc.hpp>

#include "dvslam/datasets/euroc.hpp"
#include "test_support.hpp"

using namespace dvslam;
namespace fs = std::filesystem;

TEST(Euroc, ReadsTheSharedMicroExcerpt) {
  auto seq = datasets::EurocSequence::open(test::data_path("euroc_v101_micro"));
  ASSERT_TRUE(seq) << seq.error().detail;
  // 95 images per camera; cam1's data.csv lists 4 rows without files.
  EXPECT_EQ(seq->cam0_images().size(), 95u);
  EXPECT_EQ(seq->cam1_images().size(), 95u);
  EXPECT_EQ(seq->missing_images(), 4u);
  ASSERT_EQ(seq->stereo_frames().size(), 95u);
  EXPECT_EQ(seq->stereo_frames().front().t_ns, 1403715273262142976LL);
  // Intrinsics and distortion of cam0 (sensor.yaml).
  const auto& c0 = seq->cam0().camera;
  EXPECT_EQ(c0.width, 752);
  EXPECT_EQ(c0.height, 480);
  EXPECT_DOUBLE_EQ(c0.fx, 458.654);
  EXPECT_DOUBLE_EQ(c0.cy, 248.375);
  EXPECT_DOUBLE_EQ(c0.distortion.k1, -0.28340811);
  EXPECT_DOUBLE_EQ(seq->cam0().rate_hz, 20.0);
  // The VI-sensor baseline is ≈ 0.11 m, mostly along cam0's x.
  const core::Isometry3 T01 = seq->T_cam0_cam1();
  EXPECT_NEAR(T01.translation().norm(), 0.110, 0.002);
  EXPECT_GT(T01.translation().x(), 0.10);
  // Real data is distorted: not usable as a rectified rig.
  EXPECT_FALSE(seq->rectified_rig());
  // Ground truth: the TUM substitute beside mav0 (the 4 MiB CSV is absent from the snapshot).
  ASSERT_TRUE(seq->has_ground_truth());
  EXPECT_NE(seq->ground_truth_source().find("V101_gt_evo_tum.txt"), std::string::npos);
  EXPECT_EQ(seq->ground_truth().size(), 2895u);
  const auto T = seq->ground_truth_at(seq->stereo_frames().front().t_ns, 60'000'000);
  ASSERT_TRUE(T);
  EXPECT_NEAR(T->translation().x(), 0.878895, 1e-3);
  // Images.
  auto pair = seq->load_stereo(0);
  ASSERT_TRUE(pair) << pair.error().detail;
  EXPECT_EQ(pair->first.cols, 752);
  EXPECT_EQ(pair->first.type(), CV_8UC1);
  EXPECT_FALSE(seq->load_stereo(95));
  EXPECT_TRUE(seq->odometry().empty());
  // Also opens when given the mav0 folder itself.
  EXPECT_TRUE(datasets::EurocSequence::open(test::data_path("euroc_v101_micro/mav0")));
}

TEST(Euroc, ReadsEurocGroundTruthCsv) {
  auto gt = datasets::read_euroc_groundtruth(test::data_path("tum_gt_traj/V102_groundtruth.csv"));
  ASSERT_TRUE(gt) << gt.error().detail;
  EXPECT_EQ(gt->size(), 16702u);
  EXPECT_EQ(gt->front().t_ns, 1403715524907143168LL);
  EXPECT_NEAR(gt->front().T_W_B.translation().y(), 1.996773, 1e-12);
  EXPECT_NEAR(gt->front().v_W.x(), -0.002276, 1e-12);
}

TEST(Euroc, WriterRoundTrip) {
  const std::string dir = test::scratch_dir("euroc-rt");
  datasets::EurocCamera c0, c1;
  c0.name = "cam0";
  c1.name = "cam1";
  c0.camera.width = c1.camera.width = 64;
  c0.camera.height = c1.camera.height = 48;
  c0.camera.fx = c1.camera.fx = 50;
  c0.camera.fy = c1.camera.fy = 50;
  c0.camera.cx = c1.camera.cx = 31.5;
  c0.camera.cy = c1.camera.cy = 23.5;
  c0.rate_hz = c1.rate_hz = 10;
  c0.T_B_S.linear() = core::R_B_C_forward();
  c0.T_B_S.translation() = Eigen::Vector3d(0.1, 0.06, 0.5);
  c1.T_B_S = c0.T_B_S;
  c1.T_B_S.translation() += c0.T_B_S.linear() * Eigen::Vector3d(0.12, 0, 0);
  auto w = datasets::EurocWriter::create(dir, c0, c1);
  ASSERT_TRUE(w) << w.error().detail;
  std::vector<datasets::EurocGroundTruth> gt;
  for (int k = 0; k < 5; ++k) {
    cv::Mat L(48, 64, CV_8UC1, cv::Scalar(10 * k)), R(48, 64, CV_8UC1, cv::Scalar(10 * k + 5));
    ASSERT_TRUE(w->add_stereo(100'000'000LL * (k + 1), L, R));
    datasets::EurocGroundTruth g;
    g.t_ns = 100'000'000LL * (k + 1);
    g.T_W_B = core::to_isometry(core::Pose2(0.1 * k, -0.2 * k, 0.3 * k));
    g.v_W = Eigen::Vector3d(1, 2, 0);
    gt.push_back(g);
  }
  EXPECT_FALSE(w->add_stereo(100'000'000LL, cv::Mat(48, 64, CV_8UC1), cv::Mat(48, 64, CV_8UC1)));  // out of order
  ASSERT_TRUE(w->finish(gt));
  auto seq = datasets::EurocSequence::open(dir);
  ASSERT_TRUE(seq) << seq.error().detail;
  ASSERT_EQ(seq->stereo_frames().size(), 5u);
  auto rig = seq->rectified_rig();
  ASSERT_TRUE(rig) << rig.error().detail;
  EXPECT_NEAR(rig->baseline, 0.12, 1e-12);
  EXPECT_TRUE(rig->T_B_C.isApprox(c0.T_B_S, 1e-12));
  ASSERT_EQ(seq->ground_truth().size(), 5u);
  for (std::size_t k = 0; k < 5; ++k) {
    EXPECT_TRUE(seq->ground_truth()[k].T_W_B.isApprox(gt[k].T_W_B, 1e-9));
    EXPECT_TRUE(seq->ground_truth()[k].v_W.isApprox(gt[k].v_W, 1e-9));
  }
  auto p = seq->load_stereo(3);
  ASSERT_TRUE(p);
  EXPECT_EQ(p->first.at<std::uint8_t>(0, 0), 30);
  EXPECT_EQ(p->second.at<std::uint8_t>(0, 0), 35);
  fs::remove_all(dir);
}

TEST(Euroc, CorruptLayoutsAreRejected) {
  const std::string dir = test::scratch_dir("euroc-bad");
  auto copy_micro = [&](const std::string& to) {
    fs::create_directories(to + "/mav0/cam0/data");
    fs::create_directories(to + "/mav0/cam1/data");
    fs::copy(test::data_path("euroc_v101_micro/mav0/cam0/sensor.yaml"), to + "/mav0/cam0/sensor.yaml");
    fs::copy(test::data_path("euroc_v101_micro/mav0/cam1/sensor.yaml"), to + "/mav0/cam1/sensor.yaml");
  };
  fs::create_directories(dir + "/a/mav0/cam0/data");
  fs::create_directories(dir + "/a/mav0/cam1/data");
  // No mav0.
  EXPECT_EQ(datasets::EurocSequence::open(dir + "/nothing").error().kind, "layout");
  // Missing sensor.yaml.
  EXPECT_EQ(datasets::EurocSequence::open(dir + "/a").error().kind, "layout");
  copy_micro(dir + "/a");
  // Missing data.csv.
  EXPECT_EQ(datasets::EurocSequence::open(dir + "/a").error().kind, "layout");
  std::ofstream(dir + "/a/mav0/cam0/data.csv") << "#timestamp [ns],filename\n100,100.png\nbad,line,here\n";
  std::ofstream(dir + "/a/mav0/cam1/data.csv") << "#timestamp [ns],filename\n100,100.png\n";
  auto r = datasets::EurocSequence::open(dir + "/a");
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().detail, dir + "/a/mav0/cam0/data.csv:3: expected 'timestamp,filename', got 3 fields");
  std::ofstream(dir + "/a/mav0/cam0/data.csv") << "100,../../etc/passwd\n";
  EXPECT_EQ(datasets::EurocSequence::open(dir + "/a").error().kind, "parse");
  // Rows without files are counted, not fatal.
  std::ofstream(dir + "/a/mav0/cam0/data.csv") << "100,100.png\n";
  auto ok = datasets::EurocSequence::open(dir + "/a");
  ASSERT_TRUE(ok) << ok.error().detail;
  EXPECT_EQ(ok->missing_images(), 2u);
  EXPECT_TRUE(ok->stereo_frames().empty());
  // A broken sensor.yaml names the key.
  std::ofstream(dir + "/a/mav0/cam0/sensor.yaml") << "%YAML:1.0\nT_BS:\n  cols: 4\n  rows: 4\n  data: [1, 0, 0]\nresolution: [752, 480]\n";
  r = datasets::EurocSequence::open(dir + "/a");
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().detail.find("key 'T_BS.data'"), std::string::npos) << r.error().detail;
  std::ofstream(dir + "/a/mav0/cam0/sensor.yaml")
      << "T_BS: {data: [1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1]}\nresolution: [752, 480]\nintrinsics: [-1, 1, 2, 3]\n";
  r = datasets::EurocSequence::open(dir + "/a");
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().detail.find("key 'intrinsics'"), std::string::npos) << r.error().detail;
  std::ofstream(dir + "/a/mav0/cam0/sensor.yaml") << "T_BS: [unclosed\n";
  EXPECT_EQ(datasets::EurocSequence::open(dir + "/a").error().kind, "parse");
  // A corrupt ground-truth CSV.
  copy_micro(dir + "/b");
  fs::create_directories(dir + "/b/mav0/state_groundtruth_estimate0");
  std::ofstream(dir + "/b/mav0/cam0/data.csv") << "";
  std::ofstream(dir + "/b/mav0/cam1/data.csv") << "";
  std::ofstream(dir + "/b/mav0/state_groundtruth_estimate0/data.csv") << "#t,...\n1,0,0,0,1,0,0,0\n2,0,0,0,0,0,0,0\n";
  r = datasets::EurocSequence::open(dir + "/b");
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().kind, "quaternion");
  fs::remove_all(dir);
}
