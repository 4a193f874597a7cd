// The visual motion (visual_motion.hpp), the lateral velocity of the motion model, and the pipeline
// without wheel odometry (odometry: visual / none) or with a wheel-odometry dropout (visual_fallback).
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <random>

#include "dvslam/estimation/filter_factory.hpp"
#include "dvslam/estimation/measurement_models.hpp"
#include "dvslam/estimation/motion_model.hpp"
#include "dvslam/estimation/odometry_integrator.hpp"
#include "dvslam/estimation/slam_pipeline.hpp"
#include "dvslam/estimation/visual_motion.hpp"
#include "dvslam/estimation/visual_odometry.hpp"

using namespace dvslam;
using namespace dvslam::estimation;

namespace {

/// A KITTI-like rectified rig: 1241×376, f 718 px, baseline 0.54 m, camera 1.65 m above B, looking forward.
core::StereoRig kitti_rig() {
  core::StereoRig rig;
  rig.left.fx = rig.left.fy = 718.0;
  rig.left.cx = 607.0;
  rig.left.cy = 185.0;
  rig.left.width = 1241;
  rig.left.height = 376;
  rig.baseline = 0.54;
  rig.T_B_C = core::Isometry3::Identity();
  rig.T_B_C.linear() = core::R_B_C_forward();
  rig.T_B_C.translation() = Eigen::Vector3d(0, 0, 1.65);
  return rig;
}

/// A stereo observation of p_C with pixel noise σ: (u, v, d) and the triangulated point in B with its
/// first-order covariance (ALGORITHMS.md §3.2).
struct Obs {
  double u, v, d;
  Eigen::Vector3d p_B;
  Eigen::Matrix3d C_B;
};
std::optional<Obs> observe(const core::StereoRig& rig, const Eigen::Vector3d& p_C, double sigma, std::mt19937& rng) {
  if (p_C.z() < 1.0) return std::nullopt;
  std::normal_distribution<double> n(0.0, sigma);
  const double f = rig.left.fx, b = rig.baseline;
  const double u = rig.left.cx + f * p_C.x() / p_C.z() + n(rng), v = rig.left.cy + f * p_C.y() / p_C.z() + n(rng);
  const double uR = rig.left.cx + f * (p_C.x() - b) / p_C.z() + n(rng);
  const double d = u - uR;
  if (u < 0 || u >= rig.left.width || v < 0 || v >= rig.left.height || d < 1.0) return std::nullopt;
  const double Z = f * b / d, X = (u - rig.left.cx) * b / d, Y = (v - rig.left.cy) * b / d;
  Eigen::Matrix3d J;
  J << b / d, 0, -X / d, 0, b / d, -Y / d, 0, 0, -Z / d;
  Eigen::Matrix3d S;
  S << 1, 0, 1, 0, 1, 0, 1, 0, 2;
  const Eigen::Matrix3d C_C = J * (sigma * sigma * S) * J.transpose();
  const Eigen::Matrix3d R = rig.T_B_C.linear();
  return Obs{u, v, d, rig.T_B_C * Eigen::Vector3d(X, Y, Z), R * C_C * R.transpose()};
}

/// Static points in W (a street: facades at ±8 m, the road, far points).
std::vector<Eigen::Vector3d> street(int n, std::mt19937& rng) {
  std::uniform_real_distribution<double> along(-5, 60), h(0, 6), side(0, 1), far(40, 150);
  std::vector<Eigen::Vector3d> out;
  for (int i = 0; i < n; ++i) {
    const double s = side(rng);
    if (s < 0.4)
      out.emplace_back(along(rng), 8 + h(rng) * 0.2, h(rng));
    else if (s < 0.8)
      out.emplace_back(along(rng), -8 - h(rng) * 0.2, h(rng));
    else
      out.emplace_back(far(rng), (side(rng) - 0.5) * 60, h(rng) * 3);
  }
  return out;
}

/// The 6-DoF pose of B in W: planar motion plus a small pitch / roll (a real road).
core::Isometry3 body_pose(double x, double y, double yaw, double pitch = 0, double roll = 0) {
  core::Isometry3 T = core::Isometry3::Identity();
  T.linear() = (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
                Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  T.translation() = Eigen::Vector3d(x, y, 0);
  return T;
}

/// Correspondences of the points seen from both poses (previous: triangulated; current: (u, v, d)).
std::vector<MotionPoint> correspondences(const std::vector<Eigen::Vector3d>& pts, const core::StereoRig& rig,
                                         const core::Isometry3& T_W_prev, const core::Isometry3& T_W_curr, double sigma,
                                         std::mt19937& rng) {
  std::vector<MotionPoint> out;
  const core::Isometry3 T_C_W_prev = (T_W_prev * rig.T_B_C).inverse(), T_C_W_curr = (T_W_curr * rig.T_B_C).inverse();
  for (const auto& p : pts) {
    const auto a = observe(rig, T_C_W_prev * p, sigma, rng);
    const auto b = observe(rig, T_C_W_curr * p, sigma, rng);
    if (!a || !b) continue;
    MotionPoint m;
    m.p = a->p_B;
    m.C = a->C_B;
    m.uv = Eigen::Vector2d(b->u, b->v);
    m.disparity = b->d;
    m.q = b->p_B;
    out.push_back(m);
  }
  return out;
}

Eigen::Matrix<double, 6, 1> log_error(const core::Isometry3& T_est, const core::Isometry3& T_true) {
  // δ with T_est = exp(δ) T_true (left perturbation, first order).
  const core::Isometry3 E = T_est * T_true.inverse();
  const Eigen::AngleAxisd aa(E.linear());
  Eigen::Matrix<double, 6, 1> d;
  d.head<3>() = E.translation();
  d.tail<3>() = aa.angle() * aa.axis();
  return d;
}

}  // namespace

TEST(UnicycleModel, LateralVelocityJacobianAndNoise) {
  UnicycleModel model;
  const core::Pose2 r(1.0, -2.0, 0.7);
  Control u;
  u.v = 3.0;
  u.w = 0.2;
  u.vy = 0.4;
  u.dt = 0.1;
  u.var_vy = 0.09;
  Eigen::Matrix3d F_r;
  Eigen::Matrix<double, 3, 2> F_u;
  const core::Pose2 r1 = model.predict(r, u, &F_r, &F_u);
  // The body velocity (v, vy) rotated by θ over T.
  EXPECT_NEAR(r1.x, 1.0 + 0.1 * (3.0 * std::cos(0.7) - 0.4 * std::sin(0.7)), 1e-12);
  EXPECT_NEAR(r1.y, -2.0 + 0.1 * (3.0 * std::sin(0.7) + 0.4 * std::cos(0.7)), 1e-12);
  const double h = 1e-6;
  for (int i = 0; i < 3; ++i) {
    Eigen::Vector3d dp = Eigen::Vector3d::Zero(), dm = Eigen::Vector3d::Zero();
    dp(i) = h;
    dm(i) = -h;
    const core::Pose2 a = model.predict({r.x + dp(0), r.y + dp(1), r.theta + dp(2)}, u);
    const core::Pose2 b = model.predict({r.x + dm(0), r.y + dm(1), r.theta + dm(2)}, u);
    EXPECT_NEAR(F_r(0, i), (a.x - b.x) / (2 * h), 1e-7);
    EXPECT_NEAR(F_r(1, i), (a.y - b.y) / (2 * h), 1e-7);
  }
  const Eigen::Matrix3d Q0 = model.process_noise(F_u, u.M);
  const Eigen::Matrix3d Q = model.process_noise(F_u, u, r.theta);
  const Eigen::Vector3d F_vy(-0.1 * std::sin(0.7), 0.1 * std::cos(0.7), 0);
  EXPECT_TRUE((Q - Q0).isApprox(0.09 * F_vy * F_vy.transpose(), 1e-12));
  // Without lateral velocity and noise: bitwise the wheel-odometry model.
  u.vy = 0;
  u.var_vy = 0;
  Eigen::Matrix3d F_r0;
  Eigen::Matrix<double, 3, 2> F_u0;
  const core::Pose2 r0 = model.predict(r, u, &F_r0, &F_u0);
  EXPECT_EQ(r0.x, r.x + 0.1 * 3.0 * std::cos(0.7));
  EXPECT_TRUE(model.process_noise(F_u0, u, r.theta) == model.process_noise(F_u0, u.M));
}

TEST(VisualMotion, RecoversAKnownMotionWithAnHonestCovariance) {
  const core::StereoRig rig = kitti_rig();
  std::mt19937 rng(3);
  const auto pts = street(600, rng);
  const core::Isometry3 T_W_prev = body_pose(0, 0, 0.05, 0.004, -0.003);
  const core::Isometry3 T_W_curr = body_pose(1.2, 0.05, 0.08, -0.006, 0.004);  // 1.2 m, 1.7°, a bump
  const core::Isometry3 T_true = T_W_prev.inverse() * T_W_curr;
  double nees = 0, planar_nees = 0;
  const int runs = 60;
  for (int k = 0; k < runs; ++k) {
    const auto corr = correspondences(pts, rig, T_W_prev, T_W_curr, 0.5, rng);
    ASSERT_GT(corr.size(), 100u);
    VisualMotionOptions opt;
    opt.scale_by_fit = false;    // the point covariances are exact here,
    opt.covariance_scale = 1.0;  // and the pixel errors independent (real images: the default 36)
    auto m = estimate_visual_motion(corr, rig, core::Isometry3::Identity(), opt);  // from identity: 1.2 m away
    ASSERT_TRUE(m) << m.error().detail;
    const auto e = log_error(m->T_prev_curr, T_true);
    nees += e.dot(m->covariance.ldlt().solve(e)) / runs;
    const core::Pose2 d = core::to_pose2(m->T_prev_curr), dt = core::to_pose2(T_true);
    const Eigen::Vector3d ep(d.x - dt.x, d.y - dt.y, core::wrap_angle(d.theta - dt.theta));
    planar_nees += ep.dot(m->planar_covariance.ldlt().solve(ep)) / runs;
    EXPECT_LT(e.head<3>().norm(), 0.05);
    EXPECT_GT(m->inliers, m->correspondences * 9 / 10);  // those within max_range_m
  }
  // 6-DoF NEES: χ²(6) mean 6; 60 runs: the 95 % interval of the mean is ≈ [5.2, 6.9]. Planar: 3 dof.
  EXPECT_GT(nees, 4.5);
  EXPECT_LT(nees, 8.0);
  EXPECT_GT(planar_nees, 2.0);
  EXPECT_LT(planar_nees, 4.2);
}

TEST(VisualMotion, IgnoresAMovingObjectAndWrongTracks) {
  const core::StereoRig rig = kitti_rig();
  std::mt19937 rng(11);
  const auto pts = street(400, rng);
  const core::Isometry3 T_W_prev = body_pose(0, 0, 0), T_W_curr = body_pose(1.0, 0.0, 0.03);
  auto corr = correspondences(pts, rig, T_W_prev, T_W_curr, 0.5, rng);
  const std::size_t good = corr.size();
  // A car ahead driving with us (its points keep their pixels) and random wrong associations: 40 %.
  std::uniform_real_distribution<double> U(0, 1);
  const std::size_t bad = good * 2 / 3;
  for (std::size_t i = 0; i < bad; ++i) {
    MotionPoint m;
    m.p = Eigen::Vector3d(12 + 3 * U(rng), -1 + 2 * U(rng), 0.5 + U(rng));
    m.C = Eigen::Matrix3d::Identity() * 0.01;
    const Eigen::Vector3d q_C = rig.T_B_C.inverse() * m.p;  // the same place in the current image
    if (i % 2 == 0)
      m.uv =
          Eigen::Vector2d(rig.left.cx + rig.left.fx * q_C.x() / q_C.z(), rig.left.cy + rig.left.fy * q_C.y() / q_C.z());
    else
      m.uv = Eigen::Vector2d(1241 * U(rng), 376 * U(rng));
    m.disparity = rig.left.fx * rig.baseline / q_C.z();
    m.q = m.p;
    corr.push_back(m);
  }
  auto m = estimate_visual_motion(corr, rig, core::Isometry3::Identity());
  ASSERT_TRUE(m) << m.error().detail;
  const core::Pose2 d = core::to_pose2(m->T_prev_curr);
  EXPECT_NEAR(d.x, 1.0, 0.02);
  EXPECT_NEAR(d.theta, 0.03, 0.002);
  EXPECT_LE(m->inliers, good + bad / 10);  // the outliers are not counted as inliers
}

TEST(VisualMotion, TheDefaultInflationIsAppliedToTheWholeCovariance) {
  const core::StereoRig rig = kitti_rig();
  std::mt19937 rng(8);
  const auto corr = correspondences(street(500, rng), rig, body_pose(0, 0, 0), body_pose(1, 0, 0.02), 0.5, rng);
  VisualMotionOptions one;
  one.covariance_scale = 1.0;
  one.scale_by_fit = false;
  VisualMotionOptions def;  // 36: the real-image inflation (visual_motion.hpp)
  def.scale_by_fit = false;
  EXPECT_EQ(def.covariance_scale, 36.0);
  const auto a = estimate_visual_motion(corr, rig, core::Isometry3::Identity(), one);
  const auto b = estimate_visual_motion(corr, rig, core::Isometry3::Identity(), def);
  ASSERT_TRUE(a && b);
  EXPECT_TRUE(b->T_prev_curr.isApprox(a->T_prev_curr, 1e-12));  // the estimate does not change
  EXPECT_TRUE(b->covariance.isApprox(36.0 * a->covariance, 1e-9));
  EXPECT_TRUE(b->planar_covariance.isApprox(36.0 * a->planar_covariance, 1e-9));
}

TEST(VisualMotion, RefusesTooFewOrUnusablePoints) {
  const core::StereoRig rig = kitti_rig();
  std::mt19937 rng(5);
  auto corr = correspondences(street(400, rng), rig, body_pose(0, 0, 0), body_pose(1, 0, 0), 0.5, rng);
  corr.resize(8);
  EXPECT_EQ(estimate_visual_motion(corr, rig, core::Isometry3::Identity()).error().kind, "too_few_points");
  for (auto& c : corr) c.p = Eigen::Vector3d::Constant(std::nan(""));
  corr.resize(40, corr.front());
  EXPECT_EQ(estimate_visual_motion(corr, rig, core::Isometry3::Identity()).error().kind, "too_few_points");
}

namespace {

/// Feature frames of a drive along the street: every point a track (id = index + 1).
struct Drive {
  core::StereoRig rig = kitti_rig();
  std::vector<Eigen::Vector3d> points;
  std::vector<core::Isometry3> poses;  ///< T_W_B per frame
  std::vector<core::TimeNs> stamps;
};

/// A car-like (unicycle) drive at `speed` m/s with the yaw rate w(t) = 0.045 cos(0.3 t) rad/s
/// (integrated finely), pitching and rolling a little; one frame every 0.1 s.
double yaw_rate(double t) { return 0.045 * std::cos(0.3 * t); }

Drive make_drive(int frames, std::mt19937& rng, double speed = 8.0) {
  Drive d;
  d.points = street(900, rng);
  double x = 0, y = 0, yaw = 0;
  const int sub = 100;
  for (int k = 0; k < frames; ++k) {
    const double t = 0.1 * k;
    d.poses.push_back(body_pose(x, y, yaw, 0.004 * std::sin(2 * t), 0.003 * std::cos(1.5 * t)));
    d.stamps.push_back(static_cast<core::TimeNs>(k) * 100'000'000);
    for (int i = 0; i < sub; ++i) {
      const double ts = t + 0.1 * (i + 0.5) / sub;
      const double th = yaw + 0.5 * 0.1 / sub * yaw_rate(ts);
      x += 0.1 / sub * speed * std::cos(th);
      y += 0.1 / sub * speed * std::sin(th);
      yaw += 0.1 / sub * yaw_rate(ts);
    }
  }
  return d;
}

core::FeatureFrame frame_of(const Drive& d, int k, std::mt19937& rng) {
  core::FeatureFrame f;
  f.header.stamp_ns = d.stamps[static_cast<std::size_t>(k)];
  f.frame_index = static_cast<std::uint64_t>(k);
  f.fx = d.rig.left.fx;
  f.fy = d.rig.left.fy;
  f.cx = d.rig.left.cx;
  f.cy = d.rig.left.cy;
  f.image_width = 1241;
  f.image_height = 376;
  f.baseline = d.rig.baseline;
  f.T_B_C = d.rig.T_B_C;
  const core::Isometry3 T_C_W = (d.poses[static_cast<std::size_t>(k)] * d.rig.T_B_C).inverse();
  for (std::size_t i = 0; i < d.points.size(); ++i) {
    const auto o = observe(d.rig, T_C_W * d.points[i], 0.5, rng);
    if (!o) continue;
    core::Feature feat;
    feat.u = static_cast<float>(o->u);
    feat.v = static_cast<float>(o->v);
    feat.disparity = static_cast<float>(o->d);
    feat.has_point = true;
    feat.point_B = o->p_B;
    feat.cov_B = o->C_B;
    feat.track_id = i + 1;
    feat.track_length = static_cast<std::uint32_t>(std::min(k + 1, 5));
    f.features.push_back(feat);
  }
  return f;
}

std::unique_ptr<SlamPipeline> make_pipeline(SlamPipelineOptions po) {
  FilterOptions fo;
  fo.gate_known_ids = true;
  auto f = make_filter("ekf", std::make_shared<StereoPointModel>(), fo);
  auto p = std::make_unique<SlamPipeline>(std::move(f), po);
  p->initialize({0, 0, 0}, Eigen::Vector3d(1e-8, 1e-8, 1e-10).asDiagonal());
  return p;
}

}  // namespace

TEST(SlamPipelineVisual, TracksWithoutWheelOdometryFromTheTracksItDoesNotUpdateWith) {
  std::mt19937 rng(21);
  const Drive d = make_drive(40, rng);
  SlamPipelineOptions po;
  po.odometry = SlamPipelineOptions::OdometrySource::kVisual;
  po.max_range_m = 30;
  po.tilt_sigma_rad = 0.005;          // the drive pitches and rolls by a few mrad
  po.visual.covariance_scale = 1.0;   // synthetic: independent pixel errors (real images: 36)
  auto p = make_pipeline(po);
  // A reference on the same frames whose filter has no landmark: its motion may use every track.
  auto all = std::make_unique<SlamPipeline>(make_filter("odometry", std::make_shared<StereoPointModel>(), FilterOptions{}), po);
  all->initialize({0, 0, 0}, Eigen::Vector3d(1e-8, 1e-8, 1e-10).asDiagonal());
  double se = 0;
  std::size_t excluded_total = 0;
  for (int k = 0; k < 40; ++k) {
    const auto f = frame_of(d, k, rng);
    std::size_t landmark_tracks = 0;  // features of this frame on a landmark of the EKF
    for (const auto& feat : f.features) landmark_tracks += p->filter().has_landmark(feat.track_id);
    auto out = p->add_frame(f, f.header.stamp_ns);  // needs no odometry: processed at once
    auto ref = all->add_frame(f, f.header.stamp_ns);
    ASSERT_EQ(out.size(), 1u) << "frame " << k;
    ASSERT_EQ(ref.size(), 1u) << "frame " << k;
    const auto& r = out.front();
    if (k == 0) {
      EXPECT_STREQ(r.motion, "none");
      continue;
    }
    EXPECT_STREQ(r.motion, "visual");
    EXPECT_GT(r.motion_points, 50u);
    // The landmark tracks (and this frame's new observations) are left out of the EKF's motion.
    if (k >= 3) {
      EXPECT_LE(r.motion_points + landmark_tracks / 2, ref.front().motion_points) << "frame " << k;
    }
    excluded_total += ref.front().motion_points - std::min(ref.front().motion_points, r.motion_points);
    const core::Pose2 truth = core::to_pose2(d.poses[static_cast<std::size_t>(k)]);
    se += std::pow(r.pose.x - truth.x, 2) + std::pow(r.pose.y - truth.y, 2);
  }
  EXPECT_GT(excluded_total, 1000u);
  EXPECT_LT(std::sqrt(se / 39), 0.05);  // 31 m driven
  EXPECT_EQ(p->counters().visual_motion, 39u);
  EXPECT_EQ(p->counters().constant_velocity, 0u);
  EXPECT_EQ(p->counters().frames_dropped_no_odometry, 0u);
}

TEST(SlamPipelineVisual, ConstantVelocityWithoutAnyMotionSource) {
  // A slow robot (1 m/s, within the constant-velocity model's σ_v of 1 m/s per frame interval).
  std::mt19937 rng(22);
  const Drive d = make_drive(20, rng, 1.0);
  SlamPipelineOptions po;
  po.odometry = SlamPipelineOptions::OdometrySource::kNone;
  auto p = make_pipeline(po);
  for (int k = 0; k < 20; ++k) {
    auto out = p->add_frame(frame_of(d, k, rng), d.stamps[static_cast<std::size_t>(k)]);
    ASSERT_EQ(out.size(), 1u);
    const core::Pose2 t = core::to_pose2(d.poses[static_cast<std::size_t>(k)]);
    EXPECT_LT(std::hypot(out.front().pose.x - t.x, out.front().pose.y - t.y), 0.35) << "frame " << k;
    if (k > 0) {
      EXPECT_STREQ(out.front().motion, "constant_velocity");
    }
  }
  EXPECT_EQ(p->counters().constant_velocity, 19u);
  EXPECT_EQ(p->counters().visual_motion, 0u);
  // The landmark updates carry it over 1.9 m: the first landmarks are made while the prediction still
  // starts from rest (a lag of about two frames, 0.2 m, that no later frame can see), and the error
  // stays there (0.15-0.28 m) once the velocity is learned; without the prediction it would grow by
  // 0.1 m a frame (1.9 m at the end).
  const core::Pose2 truth = core::to_pose2(d.poses.back());
  EXPECT_LT(std::hypot(p->filter().pose().x - truth.x, p->filter().pose().y - truth.y), 0.3);
}

TEST(SlamPipelineVisual, WheelOdometryDropoutFallsBackToTheVisualMotionAndBack) {
  std::mt19937 rng(23);
  const int frames = 60;
  const Drive d = make_drive(frames, rng);
  // Wheel odometry at 100 Hz from the true planar velocities; none in [2.0 s, 3.5 s).
  auto run = [&](bool fallback, std::vector<std::string>& motions) {
    SlamPipelineOptions po;
    po.visual_fallback = fallback;
    po.max_odometry_wait_ns = 0;
    auto p = make_pipeline(po);
    OdometryIntegrator integ({0.05, 0.01});
    std::mt19937 r2(4);
    double se = 0;
    int n = 0;
    for (int k = 0; k < frames; ++k) {
      const core::TimeNs t = d.stamps[static_cast<std::size_t>(k)];
      // Samples up to this frame (10 ms period), from the truth's planar motion.
      for (core::TimeNs s = (k == 0 ? 0 : d.stamps[static_cast<std::size_t>(k) - 1] + 10'000'000); s <= t;
           s += 10'000'000) {
        const double ts = core::to_seconds(s);
        const double v = 8.0, w = yaw_rate(ts);  // the drive's own controls
        const auto m = integ.add(s, v, w);
        if (ts >= 2.0 && ts < 3.5) continue;  // the dropout: the bridge publishes nothing
        p->add_odometry(m);
      }
      auto out = p->add_frame(frame_of(d, k, r2), t);
      if (out.empty()) out = p->poll(t + 1'000'000'000);  // the frame waited long enough
      for (const auto& r : out) {
        motions.push_back(r.motion);
        const core::Pose2 truth = core::to_pose2(d.poses[static_cast<std::size_t>(k)]);
        se += std::pow(r.pose.x - truth.x, 2) + std::pow(r.pose.y - truth.y, 2);
        ++n;
      }
    }
    return std::make_pair(std::sqrt(se / std::max(1, n)), p->counters());
  };
  std::vector<std::string> with, without;
  const auto [rmse_with, c_with] = run(true, with);
  const auto [rmse_without, c_without] = run(false, without);
  // With the fallback every frame is processed: wheel, then visual through the dropout, then wheel again.
  EXPECT_EQ(with.size(), static_cast<std::size_t>(frames));
  EXPECT_GE(c_with.visual_fallback, 14u);
  EXPECT_EQ(c_with.frames_dropped_no_odometry, 0u);
  ASSERT_GE(with.size(), 40u);
  EXPECT_EQ(with[10], "wheel");
  EXPECT_EQ(with[27], "visual");
  EXPECT_EQ(with.back(), "wheel");  // re-anchored after the dropout
  EXPECT_LT(rmse_with, 0.1);
  // Without it the frames of the dropout are lost.
  EXPECT_GT(c_without.frames_dropped_no_odometry + c_without.extrapolated, 10u);
  EXPECT_LT(without.size(), with.size());
}

TEST(VisualOdometryStream, IntegratesTheMotionIntoOdometryMessages) {
  std::mt19937 rng(31);
  const Drive d = make_drive(30, rng);
  VisualOdometry vo;
  EXPECT_FALSE(vo.add(frame_of(d, 0, rng)));  // the first frame: nothing to move from
  std::optional<core::Odometry> last;
  for (int k = 1; k < 30; ++k) {
    last = vo.add(frame_of(d, k, rng));
    ASSERT_TRUE(last);
    EXPECT_EQ(last->header.stamp_ns, d.stamps[static_cast<std::size_t>(k)]);
    EXPECT_GT(last->twist_covariance(0, 0), 0.0);
  }
  EXPECT_EQ(vo.failures(), 0u);
  // The dead-reckoned pose against the true motion since frame 0 (planar part).
  const core::Pose2 truth = core::to_pose2(d.poses.front().inverse() * d.poses.back());
  const core::Pose2 p = last->pose2();
  EXPECT_LT(std::hypot(p.x - truth.x, p.y - truth.y), 0.15);  // 23 m
  EXPECT_NEAR(last->linear.x(), 8.0, 0.5);
  // Its covariance grows and covers the error.
  EXPECT_GT(last->pose_covariance(0, 0), 1e-6);
  // A frame that is not newer is ignored.
  EXPECT_FALSE(vo.add(frame_of(d, 29, rng)));
}

TEST(SlamPipelineVisual, TiltNoiseWidensTheStereoPointCovariance) {
  // The same frames of a pitching, rolling drive, with and without the unmodelled-tilt noise: each
  // update's NIS uses R + σ²(a aᵀ + b bᵀ), so the mean NIS drops (and is no larger for any frame).
  std::mt19937 rng(41);
  const Drive d = make_drive(12, rng);
  std::vector<core::FeatureFrame> frames;
  for (int k = 0; k < 12; ++k) frames.push_back(frame_of(d, k, rng));
  auto mean_nis = [&](double tilt) {
    SlamPipelineOptions po;
    po.odometry = SlamPipelineOptions::OdometrySource::kVisual;
    po.visual.covariance_scale = 1.0;
    po.tilt_sigma_rad = tilt;
    auto p = make_pipeline(po);
    double nis = 0;
    int n = 0;
    for (const auto& f : frames)
      for (const auto& r : p->add_frame(f, f.header.stamp_ns)) {
        nis += r.report.nis_sum;
        n += r.report.updates;
      }
    return n > 0 ? nis / n : 0.0;
  };
  const double without = mean_nis(0.0), with = mean_nis(0.02);
  EXPECT_GT(without, 0.0);
  EXPECT_LT(with, 0.8 * without) << "without " << without << ", with " << with;
}
