// Monocular inverse-depth landmarks (ALGORITHMS.md §3.4, §4.2): Jacobians against central
// differences, initialization, the linearity index and XYZ conversion, and convergence of the EKF,
// SVSF and ASVSF on pixel observations of a simulated point field.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "dvslam/core/se3.hpp"
#include "dvslam/estimation/asvsf.hpp"
#include "dvslam/estimation/covariance_filter.hpp"
#include "dvslam/estimation/svsf.hpp"
#include "dvslam/estimation/filter_factory.hpp"
#include "dvslam/estimation/inverse_depth_model.hpp"
#include "dvslam/estimation/motion_model.hpp"
#include "numeric_jacobian.hpp"

using namespace dvslam;
using namespace dvslam::estimation;
using dvslam::test::numeric_jacobian;

namespace {

core::PinholeCamera test_camera() {
  core::PinholeCamera c;
  c.width = 640;
  c.height = 480;
  c.fx = 420;
  c.fy = 415;
  c.cx = 321.5;
  c.cy = 238.0;
  return c;
}

// Camera looking forward along the robot's x, mounted 0.2 m ahead, 0.05 m left and 0.4 m up, slightly
// pitched down.
core::Isometry3 test_mount() {
  core::Isometry3 T = core::Isometry3::Identity();
  T.linear() = Eigen::AngleAxisd(0.05, Eigen::Vector3d::UnitY()).toRotationMatrix() * core::R_B_C_forward();
  T.translation() = Eigen::Vector3d(0.2, 0.05, 0.4);
  return T;
}

core::Pose2 pose_of(const Eigen::VectorXd& v) { return {v(0), v(1), v(2)}; }

// A world point in front of the camera at pose r: depth z_c, normalized offsets (a, b).
Eigen::Vector3d point_in_front(const InverseDepthModel& m, const core::Pose2& r, double a, double b, double z_c) {
  return m.T_W_C(r) * Eigen::Vector3d(a * z_c, b * z_c, z_c);
}

}  // namespace

TEST(InverseDepthModel, DirectionAndToPointJacobians) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> U(-1, 1);
  for (int trial = 0; trial < 40; ++trial) {
    VecX6 y(6);
    y << 3 * U(rng), 3 * U(rng), 0.5 * U(rng), 3 * U(rng), 1.2 * U(rng), 0.05 + std::fabs(U(rng));
    Eigen::Vector3d dth, dph;
    const Eigen::Vector3d m = InverseDepthModel::direction(y(3), y(4), &dth, &dph);
    EXPECT_NEAR(m.norm(), 1.0, 1e-12);
    auto fm = [&](const Eigen::VectorXd& x) -> Eigen::VectorXd { return InverseDepthModel::direction(x(0), x(1)); };
    const Eigen::MatrixXd Jm = numeric_jacobian(fm, Eigen::Vector2d(y(3), y(4)));
    EXPECT_LT((Jm.col(0) - dth).norm(), 1e-8);
    EXPECT_LT((Jm.col(1) - dph).norm(), 1e-8);
    Eigen::Matrix<double, 3, 6> J;
    const Eigen::Vector3d P = InverseDepthModel::to_point(y, &J);
    EXPECT_LT((P - (y.head<3>() + m / y(5))).norm(), 1e-12);
    auto fp = [&](const Eigen::VectorXd& x) -> Eigen::VectorXd { return InverseDepthModel::to_point(VecX6(x)); };
    EXPECT_LT((numeric_jacobian(fp, y) - J).norm(), 1e-5 * (1 + J.norm())) << J;
  }
}

TEST(InverseDepthModel, PredictJacobiansMatchCentralDifferences) {
  const InverseDepthModel model(test_camera(), test_mount());
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> U(-1, 1);
  int checked = 0;
  for (int trial = 0; trial < 60; ++trial) {
    // Anchor pose, a ray from it, and a different current pose that still sees the point.
    const core::Pose2 ra(2 * U(rng), 2 * U(rng), 3 * U(rng));
    const double depth = 2.0 + 8.0 * std::fabs(U(rng));
    const Eigen::Vector3d P = point_in_front(model, ra, 0.5 * U(rng), 0.4 * U(rng), depth);
    const Eigen::Vector3d a = model.T_W_C(ra).translation(), ray = (P - a).normalized();
    VecX6 y(6);
    y << a, std::atan2(ray.y(), ray.x()), std::asin(ray.z()), 1.0 / (P - a).norm();
    // Perturb ρ off the truth: the Jacobians must hold at any linearization point.
    y(5) *= 1.0 + 0.3 * U(rng);
    const core::Pose2 r(ra.x + 0.3 * U(rng), ra.y + 0.3 * U(rng), ra.theta + 0.1 * U(rng));
    MatX3 Jr;
    MatX6 Jm;
    const auto z = model.predict(r, y, &Jr, &Jm);
    if (!z) continue;
    ++checked;
    ASSERT_EQ(Jr.rows(), 2);
    ASSERT_EQ(Jr.cols(), 3);
    ASSERT_EQ(Jm.cols(), 6);
    auto fr = [&](const Eigen::VectorXd& x) -> Eigen::VectorXd { return *model.predict(pose_of(x), y); };
    auto fy = [&](const Eigen::VectorXd& x) -> Eigen::VectorXd { return *model.predict(r, VecX6(x)); };
    const Eigen::MatrixXd Nr = numeric_jacobian(fr, r.vector()), Ny = numeric_jacobian(fy, y, 1e-7);
    EXPECT_LT((Nr - Jr).norm(), 1e-4 * (1 + Jr.norm())) << "J_z_r\n" << Jr << "\nnumeric\n" << Nr;
    EXPECT_LT((Ny - Jm).norm(), 1e-4 * (1 + Jm.norm())) << "J_z_m\n" << Jm << "\nnumeric\n" << Ny;
  }
  EXPECT_GT(checked, 40);
}

TEST(InverseDepthModel, ItsJacobiansAnnihilateThePlanarMotions) {
  // A planar motion of the robot and the landmark together moves the anchor and turns the ray's
  // azimuth: unobservable_directions must say so, or the observability-constrained Jacobians of a
  // monocular landmark would be projected onto the wrong nullspace.
  const InverseDepthModel model(test_camera(), test_mount());
  std::mt19937 rng(8);
  std::uniform_real_distribution<double> U(-1, 1);
  int checked = 0;
  for (int trial = 0; trial < 30; ++trial) {
    const core::Pose2 ra(2 * U(rng), 2 * U(rng), 3 * U(rng));
    const Eigen::Vector3d P = point_in_front(model, ra, 0.4 * U(rng), 0.3 * U(rng), 3.0 + 4.0 * std::fabs(U(rng)));
    const Eigen::Vector3d a = model.T_W_C(ra).translation(), ray = (P - a).normalized();
    VecX6 y(6);
    y << a, std::atan2(ray.y(), ray.x()), std::asin(ray.z()), 1.0 / (P - a).norm();
    const core::Pose2 r(ra.x + 0.2 * U(rng), ra.y + 0.2 * U(rng), ra.theta + 0.05 * U(rng));
    MatX3 Jr;
    MatX6 Jm;
    if (!model.predict(r, y, &Jr, &Jm)) continue;
    ++checked;
    const auto Ud = unobservable_directions(r, LandmarkKind::kInverseDepth, y);
    const Eigen::MatrixXd HU = Jr * Ud.topRows<3>() + Jm * Ud.bottomRows(6);
    EXPECT_LT(HU.norm(), 1e-6 * (1 + Jr.norm())) << HU;
  }
  EXPECT_GT(checked, 20);
}

TEST(InverseDepthModel, InitializationReprojectsAndItsJacobiansMatch) {
  const InverseDepthModel model(test_camera(), test_mount());
  std::mt19937 rng(8);
  std::uniform_real_distribution<double> U(-1, 1);
  for (int trial = 0; trial < 40; ++trial) {
    const core::Pose2 r(2 * U(rng), 2 * U(rng), 3 * U(rng));
    Observation obs;
    obs.z = Eigen::Vector2d(320 + 250 * U(rng), 240 + 180 * U(rng));
    obs.R = Eigen::Matrix2d::Identity();
    const auto init = model.initialize(r, obs);
    ASSERT_TRUE(init);
    ASSERT_EQ(init->m.size(), 6);
    EXPECT_DOUBLE_EQ(init->m(5), model.options().rho0);
    EXPECT_DOUBLE_EQ(init->P_extra(5, 5), model.options().sigma_rho * model.options().sigma_rho);
    // The new landmark projects onto its own pixel, for any inverse depth along the ray.
    for (double rho : {0.02, 0.1, 1.0}) {
      VecX6 y = init->m;
      y(5) = rho;
      const auto z = model.predict(r, y);
      ASSERT_TRUE(z);
      EXPECT_LT((*z - obs.z).norm(), 1e-6);
    }
    auto gr = [&](const Eigen::VectorXd& x) -> Eigen::VectorXd { return model.initialize(pose_of(x), obs)->m; };
    auto gz = [&](const Eigen::VectorXd& x) -> Eigen::VectorXd {
      Observation o = obs;
      o.z = x;
      return model.initialize(r, o)->m;
    };
    const Eigen::MatrixXd Nr = numeric_jacobian(gr, r.vector()), Nz = numeric_jacobian(gz, obs.z, 1e-4);
    EXPECT_LT((Nr - init->G_r).norm(), 1e-6) << "G_r\n" << init->G_r << "\nnumeric\n" << Nr;
    EXPECT_LT((Nz - init->G_z).norm(), 1e-8) << "G_z\n" << init->G_z << "\nnumeric\n" << Nz;
  }
}

TEST(InverseDepthModel, RejectsPointsBehindTheCameraAndBadInput) {
  const InverseDepthModel model(test_camera(), test_mount());
  const core::Pose2 r(0, 0, 0);
  const Eigen::Vector3d a = model.T_W_C(r).translation();
  VecX6 y(6);
  y << a, M_PI, 0.0, 0.2;  // a ray pointing backwards (robot looks along +x)
  EXPECT_FALSE(model.predict(r, y));
  y << a, 0.0, 0.0, 0.2;
  EXPECT_TRUE(model.predict(r, y));
  y(5) = std::nan("");
  EXPECT_FALSE(model.predict(r, y));
  Observation bad;
  bad.z = Eigen::Vector2d(std::nan(""), 1.0);
  bad.R = Eigen::Matrix2d::Identity();
  EXPECT_FALSE(model.initialize(r, bad));
  EXPECT_THROW(InverseDepthModel(core::PinholeCamera{0, 0, 0, 0, 0, 0, {}}, test_mount()), std::invalid_argument);
}

TEST(MonoPointModel, JacobiansMatchCentralDifferencesAndAgreeWithInverseDepth) {
  const InverseDepthModel id(test_camera(), test_mount());
  const auto pm = id.point_model();
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> U(-1, 1);
  int checked = 0;
  for (int trial = 0; trial < 40; ++trial) {
    const core::Pose2 r(2 * U(rng), 2 * U(rng), 3 * U(rng));
    const Eigen::Vector3d P = point_in_front(id, r, 0.5 * U(rng), 0.4 * U(rng), 1.0 + 9.0 * std::fabs(U(rng)));
    MatX3 Jr;
    MatX6 Jm;
    const auto z = pm->predict(r, VecX6(P), &Jr, &Jm);
    ASSERT_TRUE(z);
    ++checked;
    auto fr = [&](const Eigen::VectorXd& x) -> Eigen::VectorXd { return *pm->predict(pose_of(x), VecX6(P)); };
    auto fp = [&](const Eigen::VectorXd& x) -> Eigen::VectorXd { return *pm->predict(r, VecX6(x)); };
    EXPECT_LT((numeric_jacobian(fr, r.vector()) - Jr).norm(), 1e-4 * (1 + Jr.norm()));
    EXPECT_LT((numeric_jacobian(fp, P) - Jm).norm(), 1e-4 * (1 + Jm.norm()));
    // The same point as an inverse-depth vector anchored elsewhere predicts the same pixel.
    const Eigen::Vector3d a(P.x() - 3.0, P.y() + 1.0, 0.3);
    const Eigen::Vector3d ray = (P - a).normalized();
    VecX6 y(6);
    y << a, std::atan2(ray.y(), ray.x()), std::asin(ray.z()), 1.0 / (P - a).norm();
    const auto zi = id.predict(r, y);
    ASSERT_TRUE(zi);
    EXPECT_LT((*zi - *z).norm(), 1e-8);
  }
  EXPECT_EQ(checked, 40);
  EXPECT_FALSE(pm->initialize(core::Pose2(), Observation{1, Eigen::Vector2d(1, 1), Eigen::Matrix2d::Identity()}));
}

TEST(InverseDepthModel, LinearityIndexFallsWithParallax) {
  const InverseDepthModel model(test_camera(), test_mount());
  const core::Pose2 r0(0, 0, 0);
  const Eigen::Vector3d a = model.T_W_C(r0).translation();
  const Eigen::Vector3d P = a + Eigen::Vector3d(5.0, 1.0, 0.0);
  const Eigen::Vector3d ray = (P - a).normalized();
  VecX6 y(6);
  y << a, std::atan2(ray.y(), ray.x()), std::asin(ray.z()), 1.0 / (P - a).norm();
  const double sigma_rho = 0.02;
  double last = std::numeric_limits<double>::infinity();
  for (double dy : {0.0, 0.5, 1.0, 2.0}) {
    const double L = model.linearity_index(core::Pose2(0, -dy, 0), y, sigma_rho);
    EXPECT_LT(L, last);
    last = L;
  }
  // Without parallax L = 4 σ_ρ / ρ² / d1 = 4 σ_ρ d (|cos α| = 1).
  EXPECT_NEAR(model.linearity_index(r0, y, sigma_rho), 4 * sigma_rho / (y(5) * y(5)) / (P - a).norm(), 1e-12);
  VecX6 bad = y;
  bad(5) = -0.1;
  EXPECT_TRUE(std::isinf(model.linearity_index(r0, bad, sigma_rho)));
}

namespace {

struct MonoRun {
  double final_pos_err{0}, rmse{0}, dead_reckoning_rmse{0};
  double median_landmark_err{0};
  std::size_t landmarks{0}, converted{0}, xyz{0};
};

// The robot drives a 12 m × 6 m rounded rectangle once at 0.5 m/s (10 Hz) inside a field of points on
// walls 3 m beyond it; noisy odometry (the filter knows its covariance), 1 px pixel noise, known ids.
MonoRun run_mono(const std::string& kind) {
  auto model = std::make_shared<InverseDepthModel>(test_camera(), test_mount());
  FilterOptions fopt;
  fopt.gate_known_ids = true;  // one bad linearization must not drag the pose (as the offline runner)
  std::unique_ptr<SlamFilter> filter;
  if (kind == "svsf") {
    SvsfOptions so;
    so.pinv = PseudoInverse::kCovariance;
    filter = std::make_unique<SvsfSlam>(model, fopt, so);
  } else if (kind == "asvsf") {
    AsvsfOptions ao;
    ao.pinv = PseudoInverse::kCovariance;
    filter = std::make_unique<AsvsfSlam>(model, fopt, ao);
  } else {
    filter = make_filter(kind, model, fopt);
  }
  auto* cf = dynamic_cast<CovarianceSlamFilter*>(filter.get());
  EXPECT_NE(cf, nullptr);
  if (!cf) return {};
  cf->set_model_for_kind(model->point_model());
  std::mt19937 rng(21);
  std::normal_distribution<double> N(0, 1);
  std::uniform_real_distribution<double> U(0, 1);
  // Points on the inside faces of a 18 m × 12 m box around the route (−3…15, −3…9), z in 0…2.5 m.
  std::vector<Eigen::Vector3d> pts;
  for (int i = 0; i < 160; ++i) {
    const double s = U(rng), z = 2.5 * U(rng);
    switch (i % 4) {
      case 0: pts.emplace_back(-3 + 18 * s, -3, z); break;
      case 1: pts.emplace_back(15, -3 + 12 * s, z); break;
      case 2: pts.emplace_back(-3 + 18 * s, 9, z); break;
      default: pts.emplace_back(-3, -3 + 12 * s, z); break;
    }
  }
  const double dt = 0.1, v = 0.5;
  const double sv = 0.02, sw = 0.02;  // odometry noise (m/s, rad/s)
  UnicycleModel motion(MotionModelOptions{});
  core::Pose2 truth(0, 0, 0), dead(0, 0, 0);
  double dr2 = 0;
  filter->initialize(truth, Eigen::Vector3d(1e-6, 1e-6, 1e-8).asDiagonal());
  // Straight 12 m, quarter turn (radius 1 m), 4 m, turn, 12 m, turn, 4 m, turn: ≈ 38 m, ≈ 760 steps.
  std::vector<std::pair<double, double>> legs = {{12, 0}, {M_PI / 2, 1}, {4, 0}, {M_PI / 2, 1},
                                                 {12, 0}, {M_PI / 2, 1}, {4, 0}, {M_PI / 2, 1}};
  std::vector<double> err2;
  MonoRun out;
  for (const auto& [len, turn] : legs) {
    const double w = turn > 0 ? v / 1.0 : 0.0;
    const double dist = turn > 0 ? len * 1.0 : len;
    const int steps = static_cast<int>(std::round(dist / (v * dt)));
    for (int k = 0; k < steps; ++k) {
      Control u_true{v, w, dt, Eigen::Matrix2d::Zero()};
      truth = motion.predict(truth, u_true);
      Control u{v + sv * N(rng), w + sw * N(rng), dt, Eigen::Vector2d(sv * sv, sw * sw).asDiagonal()};
      filter->predict(u);
      dead = motion.predict(dead, u);
      dr2 += (dead.x - truth.x) * (dead.x - truth.x) + (dead.y - truth.y) * (dead.y - truth.y);
      std::vector<Observation> obs;
      const core::Isometry3 T_C_W = model->T_W_C(truth).inverse();
      for (std::size_t i = 0; i < pts.size(); ++i) {
        const Eigen::Vector3d pc = T_C_W * pts[i];
        if (pc.z() < 0.5 || pc.z() > 12) continue;
        const auto uv = test_camera().project(pc);
        if (!uv || !test_camera().in_image(*uv, 5)) continue;
        Observation o;
        o.landmark_id = i + 1;
        o.z = *uv + Eigen::Vector2d(N(rng), N(rng));
        o.R = Eigen::Matrix2d::Identity();
        obs.push_back(o);
      }
      filter->update(obs);
      out.converted += convert_linear_landmarks(*cf, *model);
      const core::Pose2 e = filter->pose();
      err2.push_back((e.x - truth.x) * (e.x - truth.x) + (e.y - truth.y) * (e.y - truth.y));
    }
  }
  const core::Pose2 e = filter->pose();
  out.final_pos_err = std::hypot(e.x - truth.x, e.y - truth.y);
  double s = 0;
  for (double x : err2) s += x;
  out.rmse = std::sqrt(s / static_cast<double>(err2.size()));
  out.dead_reckoning_rmse = std::sqrt(dr2 / static_cast<double>(err2.size()));
  std::vector<double> lerr;
  for (const auto& l : filter->landmarks()) {
    ++out.landmarks;
    const Eigen::Vector3d p = l.kind == LandmarkKind::kInverseDepth ? InverseDepthModel::to_point(l.mean)
                                                                      : Eigen::Vector3d(l.mean.head<3>());
    out.xyz += l.kind == LandmarkKind::kPoint3;
    lerr.push_back((p - pts[l.id - 1]).norm());
  }
  std::sort(lerr.begin(), lerr.end());
  if (!lerr.empty()) out.median_landmark_err = lerr[lerr.size() / 2];
  return out;
}

}  // namespace

// §4.2 in the filters: undelayed inverse-depth initialization from one pixel, updates on pixels,
// conversion to XYZ; the pose stays close to the truth and the map converges (dead reckoning with
// this odometry noise: 0.26 m RMSE, 4× to 8× worse). Known ids are gated (gate_known_ids), and SVSF /
// ASVSF use the covariance-weighted pseudo-inverse (pinv: covariance): with the Moore–Penrose H⁺ a
// 2-D pixel spreads its correction evenly over pose and the 6-D landmark, and both diverge.
TEST(MonocularFilters, InverseDepthSlamConverges) {
  for (const std::string kind : {"ekf", "svsf", "asvsf"}) {
    const MonoRun r = run_mono(kind);
    SCOPED_TRACE(kind);
    std::printf("[mono %s] position RMSE %.3f m (dead reckoning %.3f m), final %.3f m, landmarks %zu (XYZ %zu, converted %zu), median "
                "landmark error %.3f m\n",
                kind.c_str(), r.rmse, r.dead_reckoning_rmse, r.final_pos_err, r.landmarks, r.xyz, r.converted, r.median_landmark_err);
    EXPECT_LT(r.rmse, 0.15);
    EXPECT_LT(r.rmse, 0.5 * r.dead_reckoning_rmse);
    EXPECT_LT(r.final_pos_err, 0.2);
    EXPECT_EQ(r.landmarks, 160u);
    EXPECT_GT(r.converted, 140u);  // nearly every landmark became linear enough for XYZ
    EXPECT_LT(r.median_landmark_err, 0.15);
  }
}
