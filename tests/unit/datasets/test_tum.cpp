#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "dvslam/datasets/odometry_csv.hpp"
#include "dvslam/datasets/tum.hpp"
#include "test_support.hpp"

using namespace dvslam;

namespace {
std::string write(const std::string& dir, const std::string& name, const std::string& text) {
  const std::string p = dir + "/" + name;
  std::ofstream(p) << text;
  return p;
}
}  // namespace

TEST(Tum, ReadsTheSharedGroundTruthAndEstimates) {
  auto gt = datasets::read_tum_trajectory(test::data_path("tum_gt_traj/freiburg1_xyz-groundtruth.txt"));
  ASSERT_TRUE(gt) << gt.error().detail;
  EXPECT_EQ(gt->size(), 3000u);  // 3003 lines, 3 comments
  // First row: 1305031098.6659 1.3563 0.6305 1.6380 0.6132 0.5962 -0.3311 -0.3986 (exact ns).
  EXPECT_EQ(gt->front().t_ns, 1305031098665900000LL);
  EXPECT_NEAR(gt->front().T.translation().x(), 1.3563, 1e-12);
  const Eigen::Quaterniond q(gt->front().T.linear());
  const Eigen::Quaterniond ref = Eigen::Quaterniond(-0.3986, 0.6132, 0.5962, -0.3311).normalized();
  EXPECT_NEAR(std::abs(q.dot(ref)), 1.0, 1e-9);
  auto est = datasets::read_tum_trajectory(test::data_path("tum_gt_traj/freiburg1_xyz-rgbdslam.txt"));
  ASSERT_TRUE(est) << est.error().detail;
  EXPECT_EQ(est->front().t_ns, 1305031102160407000LL);
  // Scientific-notation stamps (evo's V102.txt): 1.403715529112143517e+09 s.
  auto v102 = datasets::read_tum_trajectory(test::data_path("tum_gt_traj/V102.txt"));
  ASSERT_TRUE(v102) << v102.error().detail;
  EXPECT_EQ(v102->size(), 807u - 4u);  // four rows repeat the previous stamp
  EXPECT_NEAR(static_cast<double>(v102->front().t_ns - 1403715529112143517LL), 0.0, 1e3);
  for (const char* f : {"fr2_desk_ORB.txt", "fr2_desk_groundtruth.txt"}) {
    auto t = datasets::read_tum_trajectory(test::data_path(std::string("tum_gt_traj/") + f));
    EXPECT_TRUE(t) << f << ": " << t.error().detail;
  }
}

TEST(Tum, InterpolatesBetweenSamples) {
  auto gt = datasets::read_tum_trajectory(test::data_path("tum_gt_traj/freiburg1_xyz-groundtruth.txt"));
  ASSERT_TRUE(gt);
  const auto& a = (*gt)[10];
  const auto& b = (*gt)[11];
  const core::TimeNs mid = (a.t_ns + b.t_ns) / 2;
  const auto T = datasets::interpolate_pose(*gt, mid);
  ASSERT_TRUE(T);
  EXPECT_TRUE(T->translation().isApprox(0.5 * (a.T.translation() + b.T.translation()), 1e-6));
  EXPECT_TRUE(datasets::interpolate_pose(*gt, a.t_ns)->isApprox(a.T));
  EXPECT_FALSE(datasets::interpolate_pose(*gt, gt->front().t_ns - 1));
  EXPECT_FALSE(datasets::interpolate_pose(*gt, gt->back().t_ns + 1));
  EXPECT_FALSE(datasets::interpolate_pose(*gt, mid, /*max_gap_ns=*/1000));
}

TEST(Tum, RoundTripIsExact) {
  const std::string dir = test::scratch_dir("tum-rt");
  auto gt = datasets::read_tum_trajectory(test::data_path("tum_gt_traj/freiburg1_xyz-groundtruth.txt"));
  ASSERT_TRUE(gt);
  ASSERT_TRUE(datasets::write_tum_trajectory(dir + "/t.txt", *gt));
  auto back = datasets::read_tum_trajectory(dir + "/t.txt");
  ASSERT_TRUE(back);
  ASSERT_EQ(back->size(), gt->size());
  for (std::size_t i = 0; i < gt->size(); ++i) {
    EXPECT_EQ((*back)[i].t_ns, (*gt)[i].t_ns);
    EXPECT_TRUE((*back)[i].T.isApprox((*gt)[i].T, 1e-9));
  }
  std::filesystem::remove_all(dir);
}

TEST(Tum, CorruptFilesAreRejectedWithFileAndLine) {
  const std::string dir = test::scratch_dir("tum-bad");
  auto err = [&](const std::string& text) {
    auto r = datasets::read_tum_trajectory(write(dir, "bad.txt", text));
    EXPECT_FALSE(r);
    return r ? std::string() : r.error().kind + ": " + r.error().detail;
  };
  EXPECT_NE(err("# c\n1.0 1 2 3 0 0 0 1\n2.0 1 2 3 0 0 1\n").find("bad.txt:3: expected 8 fields"), std::string::npos);
  EXPECT_NE(err("1.0 1 2 x 0 0 0 1\n").find("bad.txt:1: field 4 is not a number"), std::string::npos);
  EXPECT_NE(err("1.0 1 2 3 0 0 0 nan\n").find("bad.txt:1"), std::string::npos);
  EXPECT_NE(err("abc 1 2 3 0 0 0 1\n").find("bad time stamp"), std::string::npos);
  EXPECT_NE(err("2.0 1 2 3 0 0 0 1\n1.0 1 2 3 0 0 0 1\n").find("order"), std::string::npos);
  {
    auto dup = datasets::read_tum_trajectory(write(dir, "dup.txt", "1.0 1 2 3 0 0 0 1\n1.0 5 5 5 0 0 0 1\n2.0 1 2 3 0 0 0 1\n"));
    ASSERT_TRUE(dup);
    EXPECT_EQ(dup->size(), 2u);
    EXPECT_NEAR(dup->front().T.translation().x(), 1.0, 1e-12);
  }
  EXPECT_NE(err("1.0 1 2 3 0 0 0 0\n").find("quaternion"), std::string::npos);
  EXPECT_NE(err("# only comments\n").find("empty"), std::string::npos);
  EXPECT_NE(err(std::string("\x00\xff\xfe garbage", 12)).find("bad.txt:1"), std::string::npos);
  auto missing = datasets::read_tum_trajectory(dir + "/nope.txt");
  ASSERT_FALSE(missing);
  EXPECT_EQ(missing.error().kind, "io");
  std::filesystem::remove_all(dir);
}

TEST(OdometryCsv, RoundTripAndCorruptFiles) {
  const std::string dir = test::scratch_dir("odom-csv");
  std::vector<datasets::OdometryRecord> odo{{0, 0.0, 0.0}, {10'000'000, 0.123456789, -0.5}, {20'000'000, 0.6, 0.25}};
  ASSERT_TRUE(datasets::write_odometry_csv(dir + "/o.csv", odo));
  auto back = datasets::read_odometry_csv(dir + "/o.csv");
  ASSERT_TRUE(back);
  ASSERT_EQ(back->size(), 3u);
  EXPECT_EQ((*back)[1].t_ns, 10'000'000);
  EXPECT_DOUBLE_EQ((*back)[1].v, 0.123456789);
  EXPECT_DOUBLE_EQ((*back)[1].w, -0.5);
  std::vector<datasets::Pose2Record> gt{{0, core::Pose2(1, 2, 0.5), 0.1, 0.2}, {5, core::Pose2(-1, 3, -3.0), 0.0, 0.0}};
  ASSERT_TRUE(datasets::write_pose2_csv(dir + "/g.csv", gt));
  auto g = datasets::read_pose2_csv(dir + "/g.csv");
  ASSERT_TRUE(g);
  EXPECT_NEAR((*g)[1].pose.theta, -3.0, 1e-12);
  EXPECT_NEAR((*g)[0].w, 0.2, 1e-12);
  auto bad = [&](const std::string& text) { return datasets::read_odometry_csv(write(dir, "b.csv", text)); };
  EXPECT_EQ(bad("#t,v,w\n0,1\n").error().detail, dir + "/b.csv:2: expected 3 fields, got 2");
  EXPECT_EQ(bad("0.5,1,2\n").error().kind, "parse");  // non-integer ns
  EXPECT_EQ(bad("5,1,2\n5,1,2\n").error().kind, "order");
  EXPECT_EQ(bad("5,1,inf\n").error().kind, "parse");
  EXPECT_EQ(bad("").error().kind, "empty");
  std::filesystem::remove_all(dir);
}
