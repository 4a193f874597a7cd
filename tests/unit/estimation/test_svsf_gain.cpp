#include <gtest/gtest.h>

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <limits>

#include "dvslam/estimation/svsf_gain.hpp"

using namespace dvslam::estimation;

namespace {
VecX6 v3(double a, double b, double c) {
  VecX6 v(3);
  v << a, b, c;
  return v;
}
}  // namespace

TEST(SvsfGain, InsideAndOutsideTheBoundaryLayer) {
  const VecX6 psi = v3(0.5, 0.5, 0.5);
  const VecX6 e = v3(0.2, -1.0, 0.0);
  const VecX6 a = v3(0.25, 1.1, 0.0);
  const VecX6 g = svsf_gain(e, a, psi);
  EXPECT_DOUBLE_EQ(g(0), 0.25 / 0.5);  // |e| ≤ ψ: a/ψ
  EXPECT_DOUBLE_EQ(g(1), 1.1 / 1.0);   // |e| > ψ: a/|e|
  EXPECT_DOUBLE_EQ(g(2), 0.0);         // zero innovation and memory: no gain, no NaN
  // g ∘ e = a ∘ sat(e/ψ).
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(g(i) * e(i), a(i) * saturate(e(i) / psi(i)), 1e-15);
}

TEST(SvsfGain, ZeroAndTinyInnovationComponents) {
  const VecX6 psi = v3(0.5, 1e-3, 2.0);
  for (double tiny : {0.0, 1e-300, -1e-300, 1e-200, std::numeric_limits<double>::denorm_min()}) {
    const VecX6 e = v3(tiny, tiny, -tiny);
    const VecX6 a = v3(std::abs(tiny) + 0.01, std::abs(tiny), 0.0);  // memory term γ|ē| may be non-zero
    const VecX6 g = svsf_gain(e, a, psi);
    EXPECT_TRUE(g.allFinite());
    EXPECT_NEAR(g(0), a(0) / 0.5, 1e-12);
  }
  // A zero ψ is floored, not divided by.
  EXPECT_TRUE(svsf_gain(v3(0, 0, 0), v3(0, 0, 0), v3(0, 0, 0)).allFinite());
}

TEST(SvsfGain, Saturation) {
  EXPECT_EQ(saturate(0.3), 0.3);
  EXPECT_EQ(saturate(1.0), 1.0);
  EXPECT_EQ(saturate(7.0), 1.0);
  EXPECT_EQ(saturate(-7.0), -1.0);
}

TEST(PseudoInverse, SingularAndRectangular) {
  MatX6 A(3, 3);
  A << 1, 2, 0, 2, 4, 0, 0, 0, 3;  // rank 2
  const MatX6 Ap = pseudo_inverse(A);
  EXPECT_TRUE(Ap.allFinite());
  EXPECT_LT((A * Ap * A - A).norm(), 1e-12);
  EXPECT_LT((Ap * A * Ap - Ap).norm(), 1e-12);
  MatX6 B(2, 5);
  B << 1, 0, 2, 0, 1, 0, 1, 0, 3, 1;
  const MatX6 Bp = pseudo_inverse(B);
  EXPECT_EQ(Bp.rows(), 5);
  EXPECT_LT((B * Bp - MatX6::Identity(2, 2)).norm(), 1e-12);
  EXPECT_TRUE(pseudo_inverse(MatX6::Zero(3, 3)).isZero());
}

TEST(AsvsfGain, ReducesToTheKalmanGainInsideTheLayer) {
  // Scalar-per-axis case with diagonal S and HPHᵀ: g = HPHᵀ/S (the Kalman gain in measurement space).
  MatX6 HPH = v3(0.04, 0.01, 0.09).asDiagonal();
  MatX6 R = v3(0.01, 0.01, 0.01).asDiagonal();
  const MatX6 S = HPH + R;
  const VecX6 e = v3(0.1, -0.05, 0.02);
  const VecX6 a = e.cwiseAbs();
  const AdaptiveGain g = asvsf_gain(e, a, HPH, S, {});
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(g.g(i), HPH(i, i) / S(i, i), 1e-12);
    EXPECT_NEAR(g.correction(i), HPH(i, i) / S(i, i) * e(i), 1e-12);
  }
  EXPECT_LT((g.G * e - g.correction).norm(), 1e-14);
}

TEST(AsvsfGain, NegativeDiagonalOfPsiIsKeptSoTheGainIsTheKalmanGainInsideTheLayer) {
  // An update of office_loop (stereo point, metres): H P Hᵀ nearly rank 1 (the pose's uncertainty seen
  // through correlated x/y/z), a millimetre innovation. Ψ = S (H P Hᵀ)⁻¹ Ā then has a negative diagonal
  // entry; inside the layer the correction must still be the EKF's, H P Hᵀ S⁻¹ e.
  MatX6 HPH(3, 3), R(3, 3);
  HPH << 0.004346, -0.002934, 0.000947, -0.002934, 0.001991, -0.0006386, 0.000947, -0.0006386, 0.0002126;
  R << 0.004822, -0.003135, 0.001088, -0.003135, 0.002043, -0.0007074, 0.001088, -0.0007074, 0.0002532;
  const MatX6 S = HPH + R;
  const VecX6 e = v3(-0.005726, 0.003405, -0.001124);
  const VecX6 a = e.cwiseAbs();
  const MatX6 G_ekf = HPH * S.inverse();
  const AdaptiveGain g = asvsf_gain(e, a, HPH, S, {});
  // The case this test is about: a negative Ψ_ii, every |w_i| ≤ 1.
  EXPECT_LT(g.Psi.diagonal().minCoeff(), 0.0);
  EXPECT_LE(g.w.cwiseAbs().maxCoeff(), 1.0);
  EXPECT_LT((g.G - G_ekf).norm(), 1e-9 * G_ekf.norm());
  EXPECT_LT((g.correction - G_ekf * e).norm(), 1e-9 * (G_ekf * e).norm());
  // A floor ψ_min and the bound ψ_max apply to the positive entries (widths) only: a negative entry is
  // not rewritten, whatever its magnitude.
  AdaptiveGainOptions bounds;
  bounds.psi_min = 1e-3;
  bounds.psi_max = 0.5 * std::abs(g.Psi.diagonal().minCoeff());
  const AdaptiveGain gb = asvsf_gain(e, a, HPH, S, bounds);
  for (int i = 0; i < 3; ++i) {
    if (g.Psi(i, i) < 0.0) {
      EXPECT_EQ(gb.Psi(i, i), g.Psi(i, i)) << i;
    } else {
      EXPECT_EQ(gb.Psi(i, i), std::clamp(g.Psi(i, i), bounds.psi_min, bounds.psi_max)) << i;
    }
  }
}

TEST(AsvsfGain, PsiClampAndGuards) {
  AdaptiveGainOptions opt;
  opt.psi_min = 0.01;
  opt.psi_max = 30.0;
  // Tiny H P Hᵀ ⇒ huge Ψ ⇒ clamped to ψ_max; zero innovation ⇒ Ā floored (no division by zero).
  MatX6 HPH = v3(1e-12, 1e-12, 1e-12).asDiagonal();
  MatX6 S = HPH + MatX6(v3(0.01, 0.01, 0.01).asDiagonal());
  AdaptiveGain g = asvsf_gain(v3(0.5, 0.0, 1e-300), v3(0.5, 0.0, 1e-300), HPH, S, opt);
  for (int i = 0; i < 3; ++i) {
    EXPECT_GE(g.Psi(i, i), opt.psi_min);
    EXPECT_LE(g.Psi(i, i), opt.psi_max);
  }
  EXPECT_DOUBLE_EQ(g.Psi(0, 0), 30.0);
  EXPECT_TRUE(g.g.allFinite() && g.G.allFinite() && g.correction.allFinite() && g.Psi_inv.allFinite());
  EXPECT_NEAR(g.correction(0), 0.5 * 0.5 / 30.0, 1e-12);  // a sat(e/ψ_max)
  // Large H P Hᵀ relative to R with a tiny Ā ⇒ Ψ below ψ_min ⇒ clamped up (no floor by default).
  EXPECT_EQ(AdaptiveGainOptions{}.psi_min, 0.0);
  HPH = v3(10, 10, 10).asDiagonal();
  S = HPH + MatX6(v3(1e-6, 1e-6, 1e-6).asDiagonal());
  g = asvsf_gain(v3(1e-6, 1e-6, 1e-6), v3(1e-6, 1e-6, 1e-6), HPH, S, opt);
  for (int i = 0; i < 3; ++i) EXPECT_DOUBLE_EQ(g.Psi(i, i), opt.psi_min);
  // Singular H P Hᵀ (an unobservable direction): pseudo-inverse, finite results.
  MatX6 Hs(3, 3);
  Hs << 1, 1, 0, 1, 1, 0, 0, 0, 0;
  g = asvsf_gain(v3(0.1, -0.1, 0.0), v3(0.1, 0.1, 0.0), Hs, Hs + MatX6(v3(0.01, 0.01, 0.01).asDiagonal()), opt);
  EXPECT_TRUE(g.g.allFinite() && g.G.allFinite() && g.correction.allFinite());
  // Non-diagonal Ψ with one tiny innovation component: g_i uses the limit below ε; G stays bounded.
  HPH.resize(3, 3);
  HPH << 0.04, 0.03, 0, 0.03, 0.04, 0, 0, 0, 0.02;
  S = HPH + MatX6(v3(0.01, 0.01, 0.01).asDiagonal());
  const VecX6 e = v3(0.1, 1e-12, 0.05);
  g = asvsf_gain(e, e.cwiseAbs(), HPH, S, opt);
  EXPECT_TRUE(g.g.allFinite());
  EXPECT_LT((g.G * e - g.correction).norm(), 1e-12);
  EXPECT_LT(g.G.cwiseAbs().maxCoeff(), 1e3);
}
