#pragma once
// Helpers shared by the information-form filters (eif.cpp, seif*.cpp); not part of the public API.
#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/LU>

#include "dvslam/estimation/measurement_models.hpp"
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

/// N⁻¹ of a new landmark's augmentation in information form, N = G_z R G_zᵀ + P_extra (the noise of
/// m = g(r, z) given the pose). A monocular inverse-depth landmark's anchor is the camera position, a
/// function of the pose alone: N has no variance there and is singular, so the information form cannot
/// hold the exact dependency. The anchor is then given `kAnchorVariance` (σ 1 mm, against a pose
/// uncertainty of centimetres) — without it the EIF and the SEIF refused every monocular landmark and
/// ran as dead reckoning (issue 19). False when R is not positive definite or N not finite / PSD.
inline constexpr double kAnchorVariance = 1e-6;  // m²
inline bool augmentation_information(const LandmarkInit& init, const MatX6& R, MatX6& Ninv) {
  MatX6 Rinv;
  if (!invert_spd(MatX6(0.5 * (R + R.transpose())), Rinv)) return false;  // a singular R is malformed
  MatX6 N = init.G_z * R * init.G_z.transpose() + init.P_extra;
  N = (0.5 * (N + N.transpose())).eval();
  if (invert_spd(N, Ninv)) return true;
  N.diagonal().array() += kAnchorVariance;
  return invert_spd(N, Ninv);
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
