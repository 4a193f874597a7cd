#pragma once
// Helpers shared by the information-form filters (eif.cpp, seif.cpp); not part of the public API.
#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/LU>

#include "dvslam/estimation/types.hpp"

namespace dvslam::estimation::detail {

/// out = A⁻¹ for a symmetric positive definite A (small); false when A is not SPD or not finite.
template <class M>
bool invert_spd(const M& A, M& out) {
  if (A.rows() != A.cols() || A.rows() == 0 || !A.allFinite()) return false;
  Eigen::LLT<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 6, 6>> llt(A);
  if (llt.info() != Eigen::Success) return false;
  out = llt.solve(M::Identity(A.rows(), A.cols()));
  out = 0.5 * (out + out.transpose()).eval();
  return out.allFinite();
}

/// W = (Q⁻¹ + Φ_rr)⁻¹ of the motion update (§5.4, κ), computed as (I + Q Φ_rr)⁻¹ Q: the same matrix
/// without inverting Q, which is near-singular (rank 2 plus a tiny floor) for the unicycle model.
inline Eigen::Matrix3d motion_gain(const Eigen::Matrix3d& Q, const Eigen::Matrix3d& Phi_rr) {
  const Eigen::Matrix3d A = Eigen::Matrix3d::Identity() + Q * Phi_rr;
  Eigen::Matrix3d W = A.partialPivLu().solve(Q);
  return 0.5 * (W + W.transpose());
}

/// An observation is usable when z and R have the model's dimension and are finite.
inline bool observation_ok(const Observation& obs, int z_dim) {
  return obs.z.size() == z_dim && obs.R.rows() == z_dim && obs.R.cols() == z_dim && obs.z.allFinite() &&
         obs.R.allFinite();
}

}  // namespace dvslam::estimation::detail
