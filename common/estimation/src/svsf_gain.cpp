#include "dvslam/estimation/svsf_gain.hpp"

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace dvslam::estimation {

MatX6 pseudo_inverse(const MatX6& A) {
  if (A.size() == 0) return MatX6(A.cols(), A.rows());
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(Eigen::MatrixXd(A), Eigen::ComputeThinU | Eigen::ComputeThinV);
  const auto& sv = svd.singularValues();
  const double tol = static_cast<double>(std::max(A.rows(), A.cols())) * std::numeric_limits<double>::epsilon() *
                     (sv.size() > 0 ? sv(0) : 0.0);
  Eigen::VectorXd inv = Eigen::VectorXd::Zero(sv.size());
  for (int i = 0; i < sv.size(); ++i)
    if (sv(i) > tol && sv(i) > 0.0) inv(i) = 1.0 / sv(i);
  return svd.matrixV() * inv.asDiagonal() * svd.matrixU().transpose();
}

VecX6 svsf_gain(const VecX6& e, const VecX6& a, const VecX6& psi) {
  VecX6 g(e.size());
  for (int i = 0; i < e.size(); ++i) {
    const double p = std::max(psi(i), 1e-300);
    const double ae = std::abs(e(i));
    g(i) = ae <= p ? a(i) / p : a(i) / ae;  // |e| > ψ > 0 in the second branch: no division by zero
  }
  return g;
}

AdaptiveGain asvsf_gain(const VecX6& e, const VecX6& a, const MatX6& HPHt, const MatX6& S, const AdaptiveGainOptions& opt) {
  const int m = static_cast<int>(e.size());
  AdaptiveGain out;
  VecX6 a_floor = a.cwiseMax(opt.epsilon);
  // Ψ = (Ā⁻¹ H P Hᵀ S⁻¹)⁻¹ = S (H P Hᵀ)⁺ Ā  (§5.3, eq. 26 of the paper).
  out.Psi = S * pseudo_inverse(HPHt) * a_floor.asDiagonal();
  // The clamp (the paper's guard) bounds the layer widths: the positive diagonal entries. Ψ is a full,
  // non-symmetric matrix, and with correlated measurement axes (a stereo point's x/y/z) its diagonal is
  // negative in most updates: such an entry is no width and is left as it is. Rewriting it (to +ψ_min,
  // or to −ψ_max) gives another Ψ, and inside the layer Ā Ψ⁻¹ is then no longer H P Hᵀ S⁻¹.
  for (int i = 0; i < m; ++i) {
    double& p = out.Psi(i, i);
    if (!std::isfinite(p)) p = opt.psi_max;
    if (p > 0.0) p = std::clamp(p, opt.psi_min, opt.psi_max);
  }
  for (int i = 0; i < m; ++i)
    for (int j = 0; j < m; ++j)
      if (!std::isfinite(out.Psi(i, j))) out.Psi(i, j) = 0.0;
  out.Psi_inv = pseudo_inverse(out.Psi);
  out.w = out.Psi_inv * e;
  out.correction.resize(m);
  out.g.resize(m);
  out.G.resize(m, m);
  for (int i = 0; i < m; ++i) {
    const double s = saturate(out.w(i));
    out.correction(i) = a(i) * s;
    // g_i = a_i sat(w_i)/e_i; at |e_i| < ε its limit a_i (Ψ⁻¹)_ii (no division by a tiny e_i).
    out.g(i) = std::abs(e(i)) < opt.epsilon ? a(i) * out.Psi_inv(i, i) : out.correction(i) / e(i);
    // Row i of G: a_i (Ψ⁻¹)_i,: scaled by 1/|w_i| when saturated, so (G e)_i = a_i sat(w_i).
    out.G.row(i) = (a(i) / std::max(1.0, std::abs(out.w(i)))) * out.Psi_inv.row(i);
  }
  return out;
}

}  // namespace dvslam::estimation
