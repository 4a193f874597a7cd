// KITTI-style trajectory metrics (eval/trajectory_metrics.hpp) on trajectories with known errors.
#include <gtest/gtest.h>

#include <cmath>

#include "dvslam/datasets/kitti.hpp"
#include "dvslam/eval/trajectory_metrics.hpp"
#include "test_support.hpp"

using namespace dvslam;

namespace {
/// A camera driving along z (KITTI's forward axis) 1 m a frame, turning about −y (left) by `turn` a frame.
std::vector<core::Isometry3> drive(int n, double step, double turn) {
  std::vector<core::Isometry3> out;
  core::Isometry3 T = core::Isometry3::Identity();
  for (int i = 0; i < n; ++i) {
    out.push_back(T);
    core::Isometry3 d = core::Isometry3::Identity();
    d.linear() = Eigen::AngleAxisd(turn, -Eigen::Vector3d::UnitY()).toRotationMatrix();
    d.translation() = Eigen::Vector3d(0, 0, step);
    T = T * d;
  }
  return out;
}
}  // namespace

TEST(TrajectoryMetrics, ZeroForTheTruthItself) {
  const auto gt = drive(60, 1.0, 0.01);
  const auto m = eval::trajectory_metrics(gt, gt);
  EXPECT_NEAR(m.ate_rmse_m, 0, 1e-12);
  EXPECT_NEAR(m.rpe_trans_pct, 0, 1e-9);
  EXPECT_NEAR(m.rpe_rot_deg_m, 0, 1e-6);
  EXPECT_NEAR(m.path_length_m, 59.0, 1e-9);
  // Every start frame with 10, 20 and 30 m ahead (frame i + L exists): 50 + 40 + 30 sub-segments.
  EXPECT_EQ(m.rpe_segments, 50 + 40 + 30);
}

TEST(TrajectoryMetrics, AScaleErrorIsItsPercentageAndAnOffsetOnlyTheAte) {
  const auto gt = drive(60, 1.0, 0.0);
  auto est = drive(60, 1.02, 0.0);  // 2 % too long
  auto m = eval::trajectory_metrics(gt, est);
  EXPECT_NEAR(m.rpe_trans_pct, 2.0, 1e-9);
  EXPECT_NEAR(m.rpe_rot_deg_m, 0.0, 1e-9);
  EXPECT_NEAR(m.final_err_pct, 2.0, 1e-9);
  EXPECT_NEAR(m.final_err_m, 0.02 * 59, 1e-9);
  // Unaligned ATE: RMS of 0.02 i; the rigid alignment cannot remove a scale error, only centre it.
  double se = 0;
  for (int i = 0; i < 60; ++i) se += 0.0004 * i * i;
  EXPECT_NEAR(m.ate_rmse_m, std::sqrt(se / 60), 1e-9);
  EXPECT_LT(m.ate_se3_rmse_m, m.ate_rmse_m);
  // A constant offset of the whole trajectory: ATE 0.5 m, nothing relative, nothing after alignment.
  const core::Isometry3 off(Eigen::Translation3d(0.3, 0.4, 0.0));
  for (auto& T : est = drive(60, 1.0, 0.0)) T = off * T;
  m = eval::trajectory_metrics(gt, est);
  EXPECT_NEAR(m.ate_rmse_m, 0.5, 1e-9);
  EXPECT_NEAR(m.rpe_trans_pct, 0.0, 1e-9);
  EXPECT_NEAR(m.ate_se3_rmse_m, 0.0, 1e-6);
}

TEST(TrajectoryMetrics, AHeadingDriftGivesItsRotationError) {
  const auto gt = drive(80, 1.0, 0.0);
  const auto est = drive(80, 1.0, 0.001);  // 1 mrad a metre
  const auto m = eval::trajectory_metrics(gt, est);
  EXPECT_NEAR(m.rpe_rot_deg_m, 0.001 * 180 / M_PI, 1e-9);
  EXPECT_GT(m.rpe_trans_pct, 0.0);
}

TEST(TrajectoryMetrics, TheOfficialPosesOfKitti06AgainstThemselvesShifted) {
  auto poses = datasets::read_kitti_poses(test::data_path("kitti_odometry_06_first51/poses.txt"));
  ASSERT_TRUE(poses) << poses.error().detail;
  const auto m = eval::trajectory_metrics(*poses, *poses);
  EXPECT_NEAR(m.path_length_m, 59.9, 0.1);  // the folder's ORIGIN.txt: 59.9 m
  EXPECT_NEAR(m.rpe_trans_pct, 0.0, 1e-9);
  EXPECT_GT(m.rpe_segments, 0);
  EXPECT_THROW(eval::trajectory_metrics(*poses, std::vector<core::Isometry3>(3)), std::invalid_argument);
}
