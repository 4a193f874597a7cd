#include <gtest/gtest.h>

#include <random>

#include <Eigen/LU>

#include "dvslam/estimation/measurement_models.hpp"
#include "dvslam/estimation/motion_model.hpp"
#include "numeric_jacobian.hpp"

using namespace dvslam;
using namespace dvslam::estimation;
using dvslam::test::numeric_jacobian;

namespace {

core::Pose2 pose_of(const Eigen::VectorXd& v) { return {v(0), v(1), v(2)}; }

}  // namespace

TEST(UnicycleModel, JacobiansMatchCentralDifferences) {
  for (bool exact : {false, true}) {
    UnicycleModel model(MotionModelOptions{exact, 0, 0});
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> U(-1, 1);
    for (int trial = 0; trial < 50; ++trial) {
      const core::Pose2 r(3 * U(rng), 3 * U(rng), 3 * U(rng));
      Control u;
      u.v = 0.8 * U(rng);
      u.w = (trial % 5 == 0) ? 0.0 : 1.5 * U(rng);
      u.dt = 0.05 + 0.1 * std::abs(U(rng));
      Eigen::Matrix3d F_r;
      Eigen::Matrix<double, 3, 2> F_u;
      model.predict(r, u, &F_r, &F_u);
      auto f_r = [&](const Eigen::VectorXd& x) -> Eigen::VectorXd {
        // Unwrap θ relative to the nominal so the difference does not jump at ±π.
        core::Pose2 p = model.predict(pose_of(x), u);
        core::Pose2 p0 = model.predict(r, u);
        return Eigen::Vector3d(p.x, p.y, p0.theta + core::wrap_angle(p.theta - p0.theta));
      };
      auto f_u = [&](const Eigen::VectorXd& x) -> Eigen::VectorXd {
        Control uu = u;
        uu.v = x(0);
        uu.w = x(1);
        core::Pose2 p = model.predict(r, uu);
        core::Pose2 p0 = model.predict(r, u);
        return Eigen::Vector3d(p.x, p.y, p0.theta + core::wrap_angle(p.theta - p0.theta));
      };
      EXPECT_TRUE(F_r.isApprox(numeric_jacobian(f_r, r.vector()), 1e-6)) << "exact=" << exact << "\n" << F_r;
      if (u.w != 0.0 || !exact) {
        EXPECT_LT((F_u - numeric_jacobian(f_u, Eigen::Vector2d(u.v, u.w))).norm(), 1e-6) << "exact=" << exact << "\n" << F_u;
      }
    }
  }
}

TEST(UnicycleModel, ExactArcFollowsACircle) {
  UnicycleModel model(MotionModelOptions{true, 0, 0});
  core::Pose2 r(0, 0, 0);
  Control u{1.0, 1.0, 0.01, Eigen::Matrix2d::Zero()};
  for (int i = 0; i < 314; ++i) r = model.predict(r, u);
  // Half a circle of radius v/ω = 1 about (0, 1) after ~π seconds.
  EXPECT_NEAR(std::hypot(r.x, r.y - 1.0), 1.0, 1e-9);
}

TEST(StereoPointModel, JacobiansAndInverse) {
  StereoPointModel model;
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> U(-5, 5);
  for (int trial = 0; trial < 50; ++trial) {
    const core::Pose2 r(U(rng), U(rng), 0.6 * U(rng));
    VecX6 m(3);
    m << U(rng), U(rng), 0.5 * U(rng);
    MatX3 H_r;
    MatX6 H_m;
    const auto z = model.predict(r, m, &H_r, &H_m);
    ASSERT_TRUE(z.has_value());
    auto h_r = [&](const Eigen::VectorXd& x) -> Eigen::VectorXd { return *model.predict(pose_of(x), m, nullptr, nullptr); };
    auto h_m = [&](const Eigen::VectorXd& x) -> Eigen::VectorXd { return *model.predict(r, VecX6(x), nullptr, nullptr); };
    EXPECT_LT((Eigen::MatrixXd(H_r) - numeric_jacobian(h_r, r.vector())).norm(), 1e-7);
    EXPECT_LT((Eigen::MatrixXd(H_m) - numeric_jacobian(h_m, Eigen::VectorXd(m))).norm(), 1e-7);
    // Inverse model: g(r, h(r, m)) = m, and its Jacobians.
    Observation obs{1, *z, MatX6::Identity(3, 3)};
    const auto init = model.initialize(r, obs);
    ASSERT_TRUE(init.has_value());
    EXPECT_LT((init->m - m).norm(), 1e-12);
    auto g_r = [&](const Eigen::VectorXd& x) -> Eigen::VectorXd { return model.initialize(pose_of(x), obs)->m; };
    auto g_z = [&](const Eigen::VectorXd& x) -> Eigen::VectorXd {
      Observation o = obs;
      o.z = x;
      return model.initialize(r, o)->m;
    };
    EXPECT_LT((Eigen::MatrixXd(init->G_r) - numeric_jacobian(g_r, r.vector())).norm(), 1e-7);
    EXPECT_LT((Eigen::MatrixXd(init->G_z) - numeric_jacobian(g_z, Eigen::VectorXd(*z))).norm(), 1e-7);
  }
}

TEST(RangeBearingModel, JacobiansInverseAndWrapping) {
  RangeBearingModel model;
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> U(-5, 5);
  for (int trial = 0; trial < 50; ++trial) {
    const core::Pose2 r(U(rng), U(rng), 0.6 * U(rng));
    VecX6 m(2);
    m << U(rng), U(rng);
    if ((m - r.translation()).norm() < 0.5) continue;
    MatX3 H_r;
    MatX6 H_m;
    const auto z = model.predict(r, m, &H_r, &H_m);
    ASSERT_TRUE(z.has_value());
    const VecX6 z0 = *z;
    // Differences taken through residual() so the bearing does not jump at ±π.
    auto h_r = [&](const Eigen::VectorXd& x) -> Eigen::VectorXd {
      return z0 + model.residual(*model.predict(pose_of(x), m, nullptr, nullptr), z0);
    };
    auto h_m = [&](const Eigen::VectorXd& x) -> Eigen::VectorXd {
      return z0 + model.residual(*model.predict(r, VecX6(x), nullptr, nullptr), z0);
    };
    EXPECT_LT((Eigen::MatrixXd(H_r) - numeric_jacobian(h_r, r.vector())).norm(), 1e-6);
    EXPECT_LT((Eigen::MatrixXd(H_m) - numeric_jacobian(h_m, Eigen::VectorXd(m))).norm(), 1e-6);
    Observation obs{1, z0, MatX6::Identity(2, 2)};
    const auto init = model.initialize(r, obs);
    ASSERT_TRUE(init.has_value());
    EXPECT_LT((init->m - m).norm(), 1e-10);
    auto g_r = [&](const Eigen::VectorXd& x) -> Eigen::VectorXd { return model.initialize(pose_of(x), obs)->m; };
    auto g_z = [&](const Eigen::VectorXd& x) -> Eigen::VectorXd {
      Observation o = obs;
      o.z = x;
      return model.initialize(r, o)->m;
    };
    EXPECT_LT((Eigen::MatrixXd(init->G_r) - numeric_jacobian(g_r, r.vector())).norm(), 1e-6);
    EXPECT_LT((Eigen::MatrixXd(init->G_z) - numeric_jacobian(g_z, Eigen::VectorXd(z0))).norm(), 1e-6);
  }
  // The bearing residual is wrapped: +179° vs −179° is a 2° error, not 358°.
  VecX6 a(2), b(2);
  a << 1.0, 3.12;
  b << 1.0, -3.12;
  EXPECT_NEAR(model.residual(a, b)(1), 6.24 - 2 * M_PI, 1e-12);
  // A landmark at the robot's position is not observable.
  VecX6 here(2);
  here << 1.0, 2.0;
  EXPECT_FALSE(model.predict(core::Pose2(1.0, 2.0, 0.0), here, nullptr, nullptr).has_value());
}

// ---- Observability constraint (OC-EKF, Huang, Mourikis & Roumeliotis 2010) ----

namespace {

// [H_r H_m] U at (r, m).
Eigen::MatrixXd constraint_residual(const core::Pose2& r, LandmarkKind kind, const VecX6& m, const MatX3& H_r,
                                    const MatX6& H_m) {
  const auto U = unobservable_directions(r, kind, m);
  return H_r * U.topRows<3>() + H_m * U.bottomRows(landmark_dim(kind));
}

}  // namespace

TEST(ObservabilityConstraint, ExactJacobiansAnnihilateThePlanarMotionsAndTheProjectionRestoresIt) {
  // A planar motion of the whole state does not change any measurement: the exact Jacobians at (r, m)
  // annihilate unobservable_directions(r, m) (this checks U). At other linearization points they do
  // not; the projection makes them, is the identity on Jacobians that already do, and changes them by
  // a component in the span of Uᵀ only (the closest ones).
  StereoPointModel stereo;
  RangeBearingModel rb;
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> U(-3, 3);
  for (const MeasurementModel* model : {static_cast<const MeasurementModel*>(&stereo), static_cast<const MeasurementModel*>(&rb)}) {
    const LandmarkKind kind = model->landmark_kind();
    const int d = landmark_dim(kind);
    for (int trial = 0; trial < 20; ++trial) {
      const core::Pose2 r(U(rng), U(rng), U(rng));
      VecX6 m(d);
      m(0) = r.x + 4.0 * std::cos(r.theta) + 0.3 * U(rng);
      m(1) = r.y + 4.0 * std::sin(r.theta) + 0.3 * U(rng);
      if (d == 3) m(2) = 0.5 + 0.1 * U(rng);
      MatX3 H_r;
      MatX6 H_m;
      ASSERT_TRUE(model->predict(r, m, &H_r, &H_m));
      EXPECT_LT(constraint_residual(r, kind, m, H_r, H_m).norm(), 1e-9 * (1 + H_r.norm())) << model->name();
      // Linearized elsewhere (the latest estimates), constrained at (r, m) (the first estimates).
      const core::Pose2 r2(r.x + 0.4, r.y - 0.3, r.theta + 0.2);
      VecX6 m2 = m;
      m2(0) += 0.5;
      m2(1) -= 0.2;
      MatX3 A_r;
      MatX6 A_m;
      ASSERT_TRUE(model->predict(r2, m2, &A_r, &A_m));
      ASSERT_GT(constraint_residual(r, kind, m, A_r, A_m).norm(), 1e-3) << "the test needs a violated constraint";
      MatX3 C_r = A_r;
      MatX6 C_m = A_m;
      constrain_to_observability(r, kind, m, C_r, C_m);
      EXPECT_LT(constraint_residual(r, kind, m, C_r, C_m).norm(), 1e-9 * (1 + A_r.norm())) << model->name();
      // The change is A U (UᵀU)⁻¹ Uᵀ: its rows lie in the row space of Uᵀ.
      const auto Ud = unobservable_directions(r, kind, m);
      Eigen::MatrixXd delta(A_r.rows(), 3 + d);
      delta << A_r - C_r, A_m - C_m;
      const Eigen::MatrixXd P = Ud * (Ud.transpose() * Ud).inverse() * Ud.transpose();
      EXPECT_LT((delta - delta * P).norm(), 1e-9 * (1 + delta.norm()));
      // Idempotent: the exact Jacobians at (r, m) are left alone.
      MatX3 E_r = H_r;
      MatX6 E_m = H_m;
      constrain_to_observability(r, kind, m, E_r, E_m);
      EXPECT_LT((E_r - H_r).norm() + (E_m - H_m).norm(), 1e-9 * (1 + H_r.norm()));
    }
  }
}

TEST(RangeBearingModel, NoLandmarkFromAReadingBeyondTheInitializationRange) {
  const RangeBearingModel model(1e-3, 3.0);
  Observation near{1, Eigen::Vector2d(2.9, 0.1), MatX6::Identity(2, 2)};
  Observation far{1, Eigen::Vector2d(3.1, 0.1), MatX6::Identity(2, 2)};
  EXPECT_TRUE(model.initialize({0, 0, 0}, near));
  EXPECT_FALSE(model.initialize({0, 0, 0}, far));
  // A far reading still predicts (updates a known landmark).
  VecX6 m(2);
  m << 3.1, 0.0;
  EXPECT_TRUE(model.predict({0, 0, 0}, m, nullptr, nullptr));
}
