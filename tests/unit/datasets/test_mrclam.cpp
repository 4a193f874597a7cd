#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "dvslam/datasets/mrclam.hpp"
#include "dvslam/datasets/mrclam_sequence.hpp"
#include "test_support.hpp"

using namespace dvslam;
using namespace dvslam::datasets;

namespace {
const std::string kDir = test::data_path("mrclam/MRCLAM_Dataset6");
}

TEST(Mrclam, ParseTimeExactly) {
  core::TimeNs t = 0;
  ASSERT_TRUE(parse_time_ns("1248444189.599", t));
  EXPECT_EQ(t, 1248444189599000000LL);
  ASSERT_TRUE(parse_time_ns("12.5", t));
  EXPECT_EQ(t, 12500000000LL);
  ASSERT_TRUE(parse_time_ns("7", t));
  EXPECT_EQ(t, 7000000000LL);
  for (const char* bad : {"", "abc", "1.2.3", "1e9", "12345678901234.5", "."}) EXPECT_FALSE(parse_time_ns(bad, t)) << bad;
}

TEST(Mrclam, ReadsDataset6) {
  const auto ds = read_mrclam_dataset(kDir);
  ASSERT_TRUE(ds.ok()) << ds.error().detail;
  EXPECT_EQ(ds->landmarks.size(), 15u);
  EXPECT_EQ(ds->barcode_to_subject.at(90), 15);
  for (int robot = 1; robot <= 5; ++robot) {
    const auto r = read_mrclam_robot(*ds, robot);
    ASSERT_TRUE(r.ok()) << r.error().detail;
    EXPECT_GT(r->odometry.size(), 50000u);
    EXPECT_GT(r->measurements.size(), 1000u);
    EXPECT_GT(r->groundtruth.size(), 40000u);
    EXPECT_GT(r->skipped_robot_measurements, 0);  // other robots are seen and skipped
    for (const auto& m : r->measurements) {
      EXPECT_GE(m.subject, 6);
      EXPECT_LE(m.subject, 20);
    }
    for (std::size_t i = 1; i < r->odometry.size(); ++i) ASSERT_LE(r->odometry[i - 1].t_ns, r->odometry[i].t_ns);
  }
  const auto r1 = read_mrclam_robot(*ds, 1);
  EXPECT_EQ(r1->odometry.front().t_ns, 1248444187156000000LL);
  EXPECT_DOUBLE_EQ(r1->odometry.front().w, -0.398);
  // Robot 1 sees barcode 43, which is in no table: skipped.
  EXPECT_EQ(r1->skipped_unknown_barcodes, 1);
  EXPECT_FALSE(read_mrclam_robot(*ds, 6).ok());
}

TEST(Mrclam, SequenceStartsAtTheTruthOfTheFirstOdometrySample) {
  const auto ds = read_mrclam_dataset(kDir);
  ASSERT_TRUE(ds.ok());
  const auto r = read_mrclam_robot(*ds, 2);
  ASSERT_TRUE(r.ok());
  const auto seq = mrclam_sequence(*ds, *r);
  ASSERT_TRUE(seq.ok()) << seq.error().detail;
  EXPECT_EQ(seq->t0_ns, r->odometry.front().t_ns);
  EXPECT_EQ(seq->controls.size(), r->odometry.size());
  EXPECT_EQ(seq->landmarks.size(), 15u);
  std::size_t n = 0;
  for (const auto& f : seq->frames) {
    for (const auto& o : f.observations) {
      EXPECT_EQ(o.z.size(), 2);
      EXPECT_EQ(o.R.rows(), 2);
    }
    n += f.observations.size();
  }
  EXPECT_EQ(n, r->measurements.size());
  // The start pose is within a few mm of the nearest truth sample (the robot barely moves in 10 ms).
  double best = 1e9;
  for (const auto& p : r->groundtruth)
    if (std::llabs(p.t_ns - seq->t0_ns) < 30'000'000) best = std::min(best, (p.pose.translation() - seq->start_pose.translation()).norm());
  EXPECT_LT(best, 0.01);
}

TEST(Mrclam, CorruptFiles) {
  const auto dir = test::scratch_dir("mrclam-corrupt");
  for (const char* f : {"Barcodes.dat", "Landmark_Groundtruth.dat", "Robot1_Odometry.dat", "Robot1_Measurement.dat", "Robot1_Groundtruth.dat"})
    std::filesystem::copy_file(kDir + "/" + f, dir + "/" + f);
  ASSERT_TRUE(read_mrclam_dataset(dir).ok());
  auto append = [&](const std::string& f, const std::string& text) {
    std::ofstream o(dir + "/" + f, std::ios::app);
    o << text;
  };
  auto ds = read_mrclam_dataset(dir);
  ASSERT_TRUE(read_mrclam_robot(*ds, 1).ok());
  append("Robot1_Odometry.dat", "1248444999.000 0.1\n");
  auto r = read_mrclam_robot(*ds, 1);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().detail.find("Robot1_Odometry.dat:"), std::string::npos) << r.error().detail;
  std::filesystem::copy_file(kDir + "/Robot1_Odometry.dat", dir + "/Robot1_Odometry.dat", std::filesystem::copy_options::overwrite_existing);
  append("Robot1_Measurement.dat", "1248444999.000 x 1.0 0.1\n");
  EXPECT_FALSE(read_mrclam_robot(*ds, 1).ok());
  append("Barcodes.dat", "21 5\n");  // duplicate barcode
  EXPECT_FALSE(read_mrclam_dataset(dir).ok());
  std::filesystem::remove(dir + "/Landmark_Groundtruth.dat");
  EXPECT_FALSE(read_mrclam_dataset(dir).ok());
  EXPECT_FALSE(read_mrclam_dataset("/nonexistent").ok());
}
