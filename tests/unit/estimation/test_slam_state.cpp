#include <gtest/gtest.h>

#include <random>

#include "dvslam/estimation/slam_state.hpp"

using namespace dvslam;
using namespace dvslam::estimation;

namespace {

Eigen::MatrixXd random_spd(int n, std::mt19937& rng) {
  std::normal_distribution<double> N(0, 1);
  Eigen::MatrixXd A(n, n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) A(i, j) = N(rng);
  return A * A.transpose() + n * Eigen::MatrixXd::Identity(n, n);
}

LandmarkInit random_init(int d, int m, std::mt19937& rng) {
  std::normal_distribution<double> N(0, 1);
  LandmarkInit init{VecX6::Zero(d), MatX3::Zero(d, 3), MatX6::Zero(d, m), MatX6::Zero(d, d)};
  for (int i = 0; i < d; ++i) {
    init.m(i) = N(rng);
    for (int j = 0; j < 3; ++j) init.G_r(i, j) = N(rng);
    for (int j = 0; j < m; ++j) init.G_z(i, j) = N(rng);
  }
  return init;
}

}  // namespace

TEST(CovarianceSlamState, AugmentationMatchesTheDenseFormula) {
  std::mt19937 rng(1);
  CovarianceSlamState st;
  st.reset(core::Pose2(1, 2, 0.3), random_spd(3, rng) * 0.01);
  const LandmarkKind kinds[] = {LandmarkKind::kPoint3, LandmarkKind::kPoint2, LandmarkKind::kInverseDepth, LandmarkKind::kPoint3};
  std::uint64_t id = 10;
  for (LandmarkKind k : kinds) {
    const int d = landmark_dim(k), m = 3;
    const Eigen::MatrixXd P_before = st.P();
    const int n = st.dim();
    LandmarkInit init = random_init(d, m, rng);
    const MatX6 R = random_spd(m, rng) * 0.1;
    // Dense reference: X' = [X; g], P' = J [P 0; 0 R] Jᵀ with J = [I 0; G_r 0 G_z].
    Eigen::MatrixXd J = Eigen::MatrixXd::Zero(n + d, n + m);
    J.topLeftCorner(n, n).setIdentity();
    J.block(n, 0, d, 3) = init.G_r;
    J.block(n, n, d, m) = init.G_z;
    Eigen::MatrixXd big = Eigen::MatrixXd::Zero(n + m, n + m);
    big.topLeftCorner(n, n) = P_before;
    big.bottomRightCorner(m, m) = R;
    const Eigen::MatrixXd P_ref = J * big * J.transpose();
    const int idx = st.add_landmark(id++, k, init, R);
    ASSERT_GE(idx, 0);
    EXPECT_EQ(st.dim(), n + d);
    EXPECT_EQ(st.slot(idx).offset, n);
    EXPECT_LT((Eigen::MatrixXd(st.P()) - P_ref).norm(), 1e-9 * P_ref.norm());
    EXPECT_EQ(Eigen::VectorXd(st.landmark_mean(idx)), Eigen::VectorXd(init.m));
  }
  // A duplicate id or inconsistent sizes are refused, leaving the state unchanged.
  const int n = st.dim();
  EXPECT_EQ(st.add_landmark(10, LandmarkKind::kPoint3, random_init(3, 3, rng), MatX6::Identity(3, 3)), -1);
  EXPECT_EQ(st.add_landmark(99, LandmarkKind::kPoint3, random_init(2, 3, rng), MatX6::Identity(3, 3)), -1);
  EXPECT_EQ(st.dim(), n);
}

TEST(CovarianceSlamState, MotionTouchesOnlyThePoseRowsAndColumns) {
  std::mt19937 rng(2);
  CovarianceSlamState st;
  st.reset(core::Pose2(0, 0, 0), Eigen::Matrix3d::Identity() * 0.01);
  for (int i = 0; i < 40; ++i) st.add_landmark(static_cast<std::uint64_t>(i + 1), LandmarkKind::kPoint3, random_init(3, 3, rng), random_spd(3, rng));
  const Eigen::MatrixXd P0 = st.P();
  const int n = st.dim();
  Eigen::Matrix3d F = Eigen::Matrix3d::Identity();
  F(0, 2) = -0.3;
  F(1, 2) = 0.7;
  const Eigen::Matrix3d Q = random_spd(3, rng) * 1e-3;
  st.apply_motion(core::Pose2(1, 1, 3.5), F, Q);
  Eigen::MatrixXd Fb = Eigen::MatrixXd::Identity(n, n);
  Fb.topLeftCorner(3, 3) = F;
  Eigen::MatrixXd Qb = Eigen::MatrixXd::Zero(n, n);
  Qb.topLeftCorner(3, 3) = Q;
  const Eigen::MatrixXd ref = Fb * P0 * Fb.transpose() + Qb;
  EXPECT_LT((Eigen::MatrixXd(st.P()) - ref).norm(), 1e-10 * ref.norm());
  EXPECT_NEAR(st.pose().theta, 3.5 - 2 * M_PI, 1e-12);  // wrapped
}

TEST(CovarianceSlamState, ReparameterizationShrinkAndGrow) {
  std::mt19937 rng(3);
  CovarianceSlamState st;
  st.reset(core::Pose2(0, 0, 0), Eigen::Matrix3d::Identity() * 0.01);
  st.add_landmark(1, LandmarkKind::kPoint3, random_init(3, 3, rng), random_spd(3, rng));
  st.add_landmark(2, LandmarkKind::kInverseDepth, random_init(6, 2, rng), random_spd(2, rng));
  st.add_landmark(3, LandmarkKind::kPoint3, random_init(3, 3, rng), random_spd(3, rng));
  st.add_landmark(4, LandmarkKind::kPoint2, random_init(2, 2, rng), random_spd(2, rng));
  const Eigen::MatrixXd P0 = st.P();
  const Eigen::VectorXd X0 = st.X();
  std::normal_distribution<double> N(0, 1);
  // 6 → 3 (inverse depth → XYZ) on landmark 2, at offset 6.
  MatX6 J(3, 6);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 6; ++j) J(i, j) = N(rng);
  VecX6 m3(3);
  m3 << 1, 2, 3;
  ASSERT_TRUE(st.reparameterize(2, LandmarkKind::kPoint3, m3, J));
  const int n0 = static_cast<int>(X0.size());
  Eigen::MatrixXd Jb = Eigen::MatrixXd::Zero(n0 - 3, n0);
  Jb.topLeftCorner(6, 6).setIdentity();
  Jb.block(6, 6, 3, 6) = J;
  Jb.block(9, 12, n0 - 12, n0 - 12).setIdentity();
  const Eigen::MatrixXd ref = Jb * P0 * Jb.transpose();
  EXPECT_EQ(st.dim(), n0 - 3);
  EXPECT_LT((Eigen::MatrixXd(st.P()) - ref).norm(), 1e-10 * ref.norm());
  EXPECT_EQ(st.slot(st.find(3)).offset, 9);
  EXPECT_EQ(st.slot(st.find(4)).offset, 12);
  EXPECT_EQ(Eigen::VectorXd(st.landmark_mean(st.find(3))), X0.segment(12, 3));
  EXPECT_EQ(Eigen::VectorXd(st.landmark_mean(st.find(2))), Eigen::VectorXd(m3));
  // 3 → 6 again (growing moves the tail back).
  const Eigen::MatrixXd P1 = st.P();
  MatX6 J2(6, 3);
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j < 3; ++j) J2(i, j) = N(rng);
  VecX6 m6 = VecX6::Constant(6, 0.5);
  ASSERT_TRUE(st.reparameterize(2, LandmarkKind::kInverseDepth, m6, J2));
  const int n1 = static_cast<int>(P1.rows());
  Eigen::MatrixXd Jc = Eigen::MatrixXd::Zero(n1 + 3, n1);
  Jc.topLeftCorner(6, 6).setIdentity();
  Jc.block(6, 6, 6, 3) = J2;
  Jc.block(12, 9, n1 - 9, n1 - 9).setIdentity();
  const Eigen::MatrixXd ref2 = Jc * P1 * Jc.transpose();
  EXPECT_LT((Eigen::MatrixXd(st.P()) - ref2).norm(), 1e-10 * ref2.norm());
  // Wrong sizes or unknown ids are refused.
  EXPECT_FALSE(st.reparameterize(77, LandmarkKind::kPoint3, m3, J));
  EXPECT_FALSE(st.reparameterize(2, LandmarkKind::kPoint3, m3, MatX6::Identity(3, 3)));  // landmark 2 has 6 coordinates
  EXPECT_FALSE(st.reparameterize(2, LandmarkKind::kPoint2, m3, J));                      // mean of 3 for a 2-D kind
}

TEST(CovarianceSlamState, CapacityIsAFunctionOfTheDimension) {
  std::mt19937 rng(4);
  CovarianceSlamState a, b;
  a.reset(core::Pose2(), Eigen::Matrix3d::Identity());
  for (int i = 0; i < 100; ++i) a.add_landmark(static_cast<std::uint64_t>(i + 1), LandmarkKind::kPoint3, random_init(3, 3, rng), random_spd(3, rng));
  ASSERT_TRUE(b.assign(a.X(), a.P(), a.slots()));
  EXPECT_EQ(a.capacity(), b.capacity());
  EXPECT_GE(a.capacity(), a.dim());
  EXPECT_EQ(Eigen::MatrixXd(a.P()), Eigen::MatrixXd(b.P()));
  // Inconsistent offsets are refused.
  auto slots = a.slots();
  slots[3].offset += 1;
  EXPECT_FALSE(b.assign(a.X(), a.P(), slots));
}
