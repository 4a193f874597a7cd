// The robot frame of an uncalibrated camera from the road plane (vision/ground_plane.hpp), and the
// front-end's own motion prior on a real sequence without odometry (StereoFrontend::process_predicted).
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "dvslam/datasets/kitti.hpp"
#include "dvslam/vision/frontend.hpp"
#include "dvslam/vision/ground_plane.hpp"
#include "test_support.hpp"

using namespace dvslam;

TEST(GroundPlane, FitsAKnownPlaneDespiteClutterAndBuildsTheRobotFrame) {
  // A road 1.6 m below the camera that falls away ahead by 2° (the optical axis points 2° above the
  // plane), plus car bodies.
  const double pitch = 2.0 * M_PI / 180;
  const Eigen::Vector3d n_up(0, -std::cos(pitch), std::sin(pitch));  // camera frame: y down, z forward
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> X(-6, 6), Z(4, 24), U(0, 1);
  std::normal_distribution<double> noise(0, 0.02);
  std::vector<Eigen::Vector3d> pts;
  for (int i = 0; i < 2000; ++i) {
    // n_up · p = −1.6 on the road.
    const double x = X(rng), z = Z(rng);
    const double y = (1.6 + n_up.z() * z) / std::cos(pitch);
    pts.emplace_back(x, y + noise(rng), z);
  }
  for (int i = 0; i < 800; ++i) pts.emplace_back(X(rng), 0.8 + 0.8 * U(rng), Z(rng));  // car bodies
  const auto g = vision::fit_ground_plane(pts);
  ASSERT_TRUE(g) << g.error().detail;
  EXPECT_NEAR(g->height_m, 1.6, 0.01);
  EXPECT_LT(std::acos(std::min(1.0, g->normal_C.dot(n_up))), 0.002);
  EXPECT_GT(g->inliers, 1500u);
  // B: z up along the normal, x the optical axis projected, the camera 1.6 m above B's origin.
  const core::Isometry3& T = g->T_B_C;
  EXPECT_NEAR((T.linear() * n_up).z(), 1.0, 1e-6);
  EXPECT_NEAR(T.translation().z(), 1.6, 0.01);
  const Eigen::Vector3d axis_B = T.linear() * Eigen::Vector3d::UnitZ();  // the optical axis in B
  EXPECT_NEAR(axis_B.y(), 0.0, 1e-9);
  EXPECT_NEAR(std::atan2(axis_B.z(), axis_B.x()), pitch, 0.002);  // the axis 2° above the plane
  // Too few points, or none below the camera, is an error.
  EXPECT_EQ(vision::fit_ground_plane({}).error().kind, "too_few_points");
  std::vector<Eigen::Vector3d> wall(500, Eigen::Vector3d(0, 0, 10));
  for (auto& p : wall) p = Eigen::Vector3d(X(rng), 1.0 + U(rng), 10.0);  // a vertical wall ahead
  EXPECT_EQ(vision::fit_ground_plane(wall).error().kind, "no_plane");
}

namespace {
vision::StereoCalibration calibration_of(const datasets::KittiSequence& s) {
  vision::StereoCalibration c;
  c.left = c.right = s.calib().camera;
  c.T_R_L = core::Isometry3::Identity();
  c.T_R_L.translation() = Eigen::Vector3d(-s.calib().baseline, 0, 0);
  c.rectified = true;
  return c;
}
}  // namespace

TEST(GroundPlane, KittiRoadPlaneContainsTheDirectionOfTravel) {
  auto s = datasets::KittiSequence::open(test::data_path("kitti_odometry_06_first51"));
  ASSERT_TRUE(s) << s.error().detail;
  auto pair = s->load_stereo(0);
  ASSERT_TRUE(pair);
  const auto g = vision::estimate_ground_plane(calibration_of(*s), pair->first, pair->second);
  ASSERT_TRUE(g) << g.error().detail;
  EXPECT_NEAR(g->height_m, 1.65, 0.1);  // KITTI's camera height
  EXPECT_GT(g->inliers, 2000u);
  // The car drives in that plane: the true motion over 48 m (frames 0 → 40, in the first camera)
  // leaves it by less than 0.25° (the road's own slope changes over it).
  const Eigen::Vector3d travel = s->pose(40).translation().normalized();
  EXPECT_LT(std::abs(std::asin(travel.dot(g->normal_C))) * 180 / M_PI, 0.25);
  // The same through camera_mounting: no calibrated body frame, so the ground plane.
  std::string how;
  auto T = vision::camera_mounting(calibration_of(*s), std::nullopt, true, pair->first, pair->second, {}, &how);
  ASSERT_TRUE(T);
  EXPECT_TRUE(T->isApprox(g->T_B_C));
  EXPECT_NE(how.find("ground plane"), std::string::npos);
}

TEST(FrontendPredicted, TracksKitti06WithoutOdometryFromItsOwnMotion) {
  auto s = datasets::KittiSequence::open(test::data_path("kitti_odometry_06_first51"));
  ASSERT_TRUE(s) << s.error().detail;
  auto c = calibration_of(*s);
  c.T_B_L = core::Isometry3::Identity();
  c.T_B_L.linear() = core::R_B_C_forward();
  vision::StereoFrontend fe(vision::StereoFrontendOptions{}, c);
  const core::Isometry3 T_C_B = c.T_B_L.inverse();
  for (std::size_t i = 0; i < 10; ++i) {
    auto pair = s->load_stereo(i);
    ASSERT_TRUE(pair);
    auto f = fe.process_predicted(pair->first, pair->second, s->time(i));
    ASSERT_TRUE(f) << f.error().detail;
    if (i == 0) continue;
    // Frame 1 bootstraps from identity (1.2 m away) with the wide search; the others predict.
    ASSERT_TRUE(fe.last_motion()) << "frame " << i;
    const core::Isometry3 truth_C = s->pose(i - 1).inverse() * s->pose(i);  // camera motion
    const core::Isometry3 est_C = T_C_B * fe.last_motion()->T_prev_curr * c.T_B_L;
    EXPECT_LT((est_C.translation() - truth_C.translation()).norm(), 0.03 * truth_C.translation().norm())
        << "frame " << i;
    EXPECT_LT(Eigen::AngleAxisd(est_C.linear().transpose() * truth_C.linear()).angle(), 0.003) << "frame " << i;
    EXPECT_GT(fe.last_track_stats().continued, 200u) << "frame " << i;
  }
}
