// Visual motion (stereo reprojection Gauss–Newton): a static scene seen from two poses, plus a cluster
// of points on an object that moves between the frames (KITTI raw 0005's cyclist ahead). Huber alone
// keeps those points with a weight √(gate/χ²) and is pulled; the least-squares refit on the gated
// inliers recovers the motion of the static scene.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>

#include "dvslam/estimation/visual_motion.hpp"

using namespace dvslam;
using namespace dvslam::estimation;

namespace {

// A rider of 16 points moving 0.25 m forward in the frame: its points are 4-10 σ off the static
// motion, inside Huber's linear zone. (A cluster that straddles the gate, e.g. 0.15 m, is not helped:
// the hard gate then keeps the points that happen to fall inside it, 5.8 → 8.7 mm in this scene.)
constexpr int kRider = 16;
constexpr double kRiderDx = 0.25;

core::StereoRig kitti_like_rig() {
  core::StereoRig rig;
  rig.left.fx = rig.left.fy = 721.5;
  rig.left.cx = 609.6;
  rig.left.cy = 172.9;
  rig.left.width = 1242;
  rig.left.height = 375;
  rig.baseline = 0.537;
  // Camera 1.65 m above the ground, optical axis along x of B (z of C), C: x right, y down.
  Eigen::Matrix3d R_BC;
  R_BC << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  rig.T_B_C = core::Isometry3::Identity();
  rig.T_B_C.linear() = R_BC;
  rig.T_B_C.translation() = Eigen::Vector3d(0, 0, 1.65);
  return rig;
}

/// A point of B_{k−1} seen in the current frame (T = T_prev_curr) with pixel noise σ; false if not visible.
bool observe(const core::StereoRig& rig, const Eigen::Vector3d& p_prev, const Eigen::Vector3d& p_curr_B, double sigma,
             std::mt19937_64& rng, MotionPoint& m) {
  std::normal_distribution<double> n(0.0, sigma);
  const core::Isometry3 T_C_B = rig.T_B_C.inverse();
  const Eigen::Vector3d c0 = T_C_B * p_prev, c1 = T_C_B * p_curr_B;
  if (c0.z() < 2.0 || c1.z() < 2.0) return false;
  const double fb = rig.left.fx * rig.baseline;
  // Previous frame: triangulated from noisy (u, v, d), as the front-end does.
  const double u0 = rig.left.cx + rig.left.fx * c0.x() / c0.z() + n(rng),
               v0 = rig.left.cy + rig.left.fy * c0.y() / c0.z() + n(rng);
  const double d0 = fb / c0.z() + n(rng) * std::sqrt(2.0);
  if (d0 < 2.0) return false;
  const double Z = fb / d0;
  const Eigen::Vector3d q0((u0 - rig.left.cx) * Z / rig.left.fx, (v0 - rig.left.cy) * Z / rig.left.fy, Z);
  Eigen::Matrix3d J;  // ∂(X, Y, Z)/∂(u, v, d)
  J << Z / rig.left.fx, 0, -q0.x() / d0, 0, Z / rig.left.fy, -q0.y() / d0, 0, 0, -Z / d0;
  Eigen::Matrix3d S;
  S << 1, 0, 1, 0, 1, 0, 1, 0, 2;
  m.p = rig.T_B_C * q0;
  m.C = rig.T_B_C.linear() * (J * (sigma * sigma * S) * J.transpose()) * rig.T_B_C.linear().transpose();
  m.uv = Eigen::Vector2d(rig.left.cx + rig.left.fx * c1.x() / c1.z() + n(rng),
                         rig.left.cy + rig.left.fy * c1.y() / c1.z() + n(rng));
  m.disparity = fb / c1.z() + n(rng) * std::sqrt(2.0);
  m.q = rig.T_B_C * c1;  // the current point (exact: only the RANSAC start uses it)
  const double u = m.uv.x(), v = m.uv.y();
  return u > 0 && u < rig.left.width && v > 0 && v < rig.left.height && m.disparity > 1.0;
}

/// Mean |Δx error| over `runs` scenes for the given refit iterations.
double mean_forward_error(int inlier_iterations, int runs) {
  const core::StereoRig rig = kitti_like_rig();
  core::Isometry3 T = core::Isometry3::Identity();  // B_k in B_{k−1}: 0.42 m ahead, turning right
  T.linear() = Eigen::AngleAxisd(-0.015, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(0.42, -0.01, 0.0);
  VisualMotionOptions opt;
  opt.inlier_iterations = inlier_iterations;
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> ux(-1.0, 1.0), range(5.0, 40.0);
  double err = 0;
  for (int r = 0; r < runs; ++r) {
    std::vector<MotionPoint> pts;
    // Static scene: points on both sides of the road, 0.2-6 m high.
    while (pts.size() < 140) {
      const double x = range(rng), side = ux(rng) > 0 ? 1.0 : -1.0;
      const Eigen::Vector3d p(x, side * (3.0 + 4.0 * std::abs(ux(rng))), 0.2 + 3.0 * (1.0 + ux(rng)));
      MotionPoint m;
      if (observe(rig, p, T.inverse() * p, 0.3, rng, m)) pts.push_back(m);
    }
    // The rider, 8 m ahead and slightly right.
    for (int i = 0; i < kRider; ++i) {
      const Eigen::Vector3d p(8.0 + 0.2 * ux(rng), -1.5 + 0.3 * ux(rng), 0.8 + 0.6 * (1.0 + ux(rng)));
      const Eigen::Vector3d moved = p + Eigen::Vector3d(kRiderDx, 0.0, 0.0);
      MotionPoint m;
      if (observe(rig, p, T.inverse() * moved, 0.3, rng, m)) pts.push_back(m);
    }
    auto est = estimate_visual_motion(pts, rig, T, opt);
    EXPECT_TRUE(est.ok());
    if (!est) continue;
    err += std::abs(est->T_prev_curr.translation().x() - T.translation().x()) / runs;
  }
  return err;
}

}  // namespace

TEST(VisualMotion, InlierRefitRemovesTheHuberPullOfAMovingObject) {
  const double huber = mean_forward_error(0, 20), refit = mean_forward_error(5, 20);
  std::printf("mean |dx error|: Huber %.4f m, with the inlier refit %.4f m\n", huber, refit);
  // Huber alone is pulled by ~1 cm per frame (measured 9.5 mm); the refit is near the noise level (3.5 mm).
  EXPECT_GT(huber, 2.0 * refit);
  EXPECT_LT(refit, 0.004);
}
