// Real relative pose (issue acceptance): stereo 3D points of KITTI seq 06 frame 12 (left + right)
// matched to frame 13's left image, PnP + RANSAC; translation within 5 % of the ground truth.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <sstream>

#include "dvslam/datasets/stereo_calibration.hpp"
#include "dvslam/vision/calibration.hpp"
#include "dvslam/vision/matching.hpp"
#include "dvslam/vision/motion.hpp"
#include "dvslam/vision/stereo.hpp"
#include "dvslam/vision/surf.hpp"
#include "vision_test_util.hpp"

using namespace dvslam;
using namespace dvslam::vision;
using namespace dvslam::vision::testing;

namespace {

/// KITTI odometry ground truth: line i (0-based) = frame i, 12 numbers = row-major 3×4 T_W_C (cam0 of
/// frame i in the frame of cam0 at frame 0).
std::vector<core::Isometry3> read_kitti_poses(const std::string& path) {
  std::vector<core::Isometry3> out;
  std::ifstream in(path);
  for (std::string line; std::getline(in, line);) {
    std::stringstream ss(line);
    std::vector<double> v;
    for (double x; ss >> x;) v.push_back(x);
    if (v.size() != 12) continue;
    core::Isometry3 T = core::Isometry3::Identity();
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) T.linear()(r, c) = v[static_cast<std::size_t>(4 * r + c)];
      T.translation()(r) = v[static_cast<std::size_t>(4 * r + 3)];
    }
    out.push_back(T);
  }
  return out;
}

}  // namespace

TEST(KittiRelativePose, StereoPnpTranslationWithinFivePercentOfGroundTruth) {
  auto calib = datasets::read_kitti_pyslam(kitti("seq06_pyslam/calib_from_pyslam_KITTI04-12.txt"));
  ASSERT_TRUE(calib.ok()) << calib.error().detail;
  const StereoRectifier rect(*calib);  // KITTI images are rectified: identity
  const core::StereoRig& rig = rect.rig();
  const cv::Mat L12 = load_gray(kitti("seq06_pyslam/kitti06-12.png"));
  const cv::Mat R12 = load_gray(kitti("seq06_pyslam/kitti06-12-R.png"));
  const cv::Mat L13 = load_gray(kitti("seq06_pyslam/kitti06-13.png"));
  ASSERT_EQ(L12.cols, rig.left.width);

  Surf surf;
  auto f12 = surf.detect_and_describe(L12);
  auto r12 = surf.detect_and_describe(R12);
  auto f13 = surf.detect_and_describe(L13);
  ASSERT_TRUE(f12.ok() && r12.ok() && f13.ok());
  const auto stereo = match_stereo(*f12, *r12, StereoMatchOptions{}, L12, R12);
  TriangulationOptions to;
  to.max_range = 60.0;
  std::vector<int> point_of(f12->size(), -1);
  std::vector<Eigen::Vector3d> points;
  for (const auto& m : stereo)
    if (auto p = triangulate_stereo(rig, m.u, m.v, m.disparity, to)) {
      point_of[static_cast<std::size_t>(m.left)] = static_cast<int>(points.size());
      points.push_back(p->p_C);
    }
  // Temporal matches 12 → 13 (left images).
  const auto temporal = match_brute_force(*f12, *f13);
  std::vector<Eigen::Vector3d> obj;
  std::vector<Eigen::Vector2d> img;
  for (const auto& m : temporal) {
    const int pi = point_of[static_cast<std::size_t>(m.query)];
    if (pi < 0) continue;
    obj.push_back(points[static_cast<std::size_t>(pi)]);
    const auto& k = f13->keypoints[static_cast<std::size_t>(m.train)];
    img.emplace_back(k.x, k.y);
  }
  auto pnp = solve_pnp_ransac(obj, img, rig.left);
  ASSERT_TRUE(pnp.ok()) << pnp.error().detail;

  // Ground truth: lines 12 and 13 (0-based) of 06_poses.txt are frames 12 and 13 (line 0 is the
  // identity of frame 0); T_12_13 = T_W_12⁻¹ T_W_13 is camera 13 in camera 12.
  const auto gt = read_kitti_poses(kitti("poses/06_poses.txt"));
  ASSERT_GT(gt.size(), 13u);
  EXPECT_TRUE(gt[0].isApprox(core::Isometry3::Identity(), 1e-9));
  const core::Isometry3 T_12_13_gt = gt[12].inverse() * gt[13];
  const core::Isometry3 T_12_13 = pnp->T_cur_ref.inverse();  // T_cur_ref = T_13_12
  const Eigen::Vector3d t_gt = T_12_13_gt.translation(), t = T_12_13.translation();
  const double err = (t - t_gt).norm() / t_gt.norm();
  const double rot_err_deg =
      Eigen::AngleAxisd(T_12_13.linear().transpose() * T_12_13_gt.linear()).angle() * 180.0 / M_PI;
  std::printf(
      "KITTI 06 12->13: %zu stereo matches, %zu points, %zu temporal 3D-2D, %zu PnP inliers (rms %.2f px)\n"
      "  t_est = (%.4f, %.4f, %.4f) |t| = %.4f m; t_gt = (%.4f, %.4f, %.4f) |t| = %.4f m\n"
      "  translation error %.4f m = %.2f %% of |t_gt|; rotation error %.3f deg\n",
      stereo.size(), points.size(), obj.size(), pnp->inliers.size(), pnp->rms_px, t.x(), t.y(), t.z(), t.norm(),
      t_gt.x(), t_gt.y(), t_gt.z(), t_gt.norm(), (t - t_gt).norm(), 100 * err, rot_err_deg);
  EXPECT_NEAR(t_gt.norm(), 1.2, 0.05);
  EXPECT_LT(err, 0.05);
  EXPECT_LT(rot_err_deg, 0.5);
  EXPECT_GT(pnp->inliers.size(), 100u);
}

TEST(Pnp, RecoversAKnownPoseAndRejectsDegenerateInput) {
  core::PinholeCamera cam;
  cam.fx = cam.fy = 500;
  cam.cx = 320;
  cam.cy = 240;
  core::Isometry3 T = core::Isometry3::Identity();
  T.linear() = Eigen::AngleAxisd(0.1, Eigen::Vector3d(0.2, 1, 0.1).normalized()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(0.3, -0.1, 0.8);
  std::mt19937 rng(41);
  std::uniform_real_distribution<double> u(-3, 3), z(4, 20);
  std::normal_distribution<double> n(0, 0.3);
  std::vector<Eigen::Vector3d> obj;
  std::vector<Eigen::Vector2d> img;
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector3d p(u(rng), u(rng), z(rng));
    const auto px = cam.project(T * p);
    if (!px) continue;
    obj.push_back(p);
    img.push_back(i % 5 == 0 ? Eigen::Vector2d(u(rng) * 100 + 320, u(rng) * 80 + 240)
                             : Eigen::Vector2d(*px + Eigen::Vector2d(n(rng), n(rng))));
  }
  auto r = solve_pnp_ransac(obj, img, cam);
  ASSERT_TRUE(r.ok()) << r.error().detail;
  EXPECT_LT((r->T_cur_ref.translation() - T.translation()).norm(), 0.05);
  EXPECT_GT(r->inliers.size(), 140u);
  EXPECT_LT(r->inliers.size(), 170u);  // the 20 % outliers are out
  EXPECT_EQ(solve_pnp_ransac({obj.begin(), obj.begin() + 5}, {img.begin(), img.begin() + 5}, cam).error().kind,
            "too_few_points");
  EXPECT_EQ(solve_pnp_ransac(obj, {img.begin(), img.begin() + 5}, cam).error().kind, "size_mismatch");
}
