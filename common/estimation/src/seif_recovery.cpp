#include "seif_impl.hpp"

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <Eigen/SparseCholesky>
#include <algorithm>
#include <limits>
#include <tuple>
#include <vector>

namespace dvslam::estimation::seif_detail {

namespace {

using SparseLLT = Eigen::SimplicialLLT<Eigen::SparseMatrix<double>, Eigen::Lower, Eigen::AMDOrdering<int>>;

}  // namespace

// ---------------------------------------------------------------------------------------------------
// Mean recovery (amortized; exact by conjugate gradients or sparse Cholesky) and covariance recovery
// (the pose's, the landmarks' from the factorization or a Markov blanket) (seif_impl.hpp).
// ---------------------------------------------------------------------------------------------------

// ---- mean recovery ----
template <int D>
void SeifCore<D>::recover_mean_amortized(int sweeps, int batch) {
  if (joint_) {
    solve_active_joint();
  } else {
    for (int s = 0; s < sweeps; ++s) {
      cd_pose();
      for (std::size_t t = 0; t < info_.num_pose_links(); ++t) cd_landmark(info_.pose_link_landmark(t));
    }
  }
  const std::size_t n = mu_.size();
  for (int b = 0; b < batch && n > 0; ++b) {
    if (cursor_ >= n) cursor_ = 0;
    const auto i = static_cast<std::uint32_t>(cursor_++);
    if (!info_.linked_to_pose(i)) cd_landmark(i);
  }
  if (cursor_ >= n) cursor_ = 0;
  touch();
}

template <int D>
void SeifCore<D>::recover_active_joint() {
  solve_active_joint();
  touch();
}

template <int D>
bool SeifCore<D>::recover_mean_exact() {
  Eigen::VectorXd x;
  if (!solve_exact(&x)) return false;
  mu_r_ = x.head<3>();
  for (std::size_t i = 0; i < mu_.size(); ++i) {
    mu_[i] = x.segment<D>(static_cast<Eigen::Index>(Info::offset(static_cast<std::uint32_t>(i))));
    regrid(static_cast<std::uint32_t>(i));
  }
  wrap_heading();
  touch();
  return true;
}

/// μ = Ω⁻¹ ξ: conjugate gradients on a large state, the sparse Cholesky factorization otherwise or
/// when CG fails.
template <int D>
bool SeifCore<D>::solve_exact(Eigen::VectorXd* x) const {
  const Eigen::VectorXd b = full_xi();
  if (solve_cg(b, x)) return true;
  const Eigen::SparseMatrix<double> S = info_.to_sparse_lower();
  SparseLLT llt(S);
  ++exact_cholesky_;
  if (llt.info() != Eigen::Success) return false;
  *x = llt.solve(b);
  return x->allFinite();
}

/// Ω x = b by CG (pcg) from the filter's μ, when the state has at least exact_cg_min_dim dimensions.
/// False (x unspecified) when the state is smaller or CG failed: the caller factorizes.
template <int D>
bool SeifCore<D>::solve_cg(const Eigen::VectorXd& b, Eigen::VectorXd* x) const {
  if (opt_.exact_cg_min_dim <= 0 || info_.dim() < static_cast<std::size_t>(opt_.exact_cg_min_dim)) return false;
  *x = mean_vector();
  if (pcg(b, *x)) {
    ++exact_cg_;
    return true;
  }
  ++exact_cg_failed_;
  return false;
}

/// Ω x = b by conjugate gradients, preconditioned with Ω's block diagonal M (the 3×3 pose block and
/// every landmark's D×D block, inverted once), matrix-free on the block-sparse storage: one Ω·p
/// (O(nnz)) per iteration, O(n) scratch memory reused across calls, started at x. Converged when the
/// TRUE residual ‖b − Ω x‖ ≤ exact_cg_tolerance ‖b‖: the recursively updated residual drifts away
/// from it in floating point, so when it passes the true one is recomputed, and the iteration
/// restarts from it if that does not pass. False on a breakdown (pᵀΩp ≤ 0 or a block of M not
/// positive definite: Ω is not PD), non-finite values or exact_cg_max_iterations (0: n) iterations.
template <int D>
bool SeifCore<D>::pcg(const Eigen::VectorXd& b, Eigen::VectorXd& x) const {
  const auto n = static_cast<Eigen::Index>(info_.dim());
  const auto N = static_cast<std::uint32_t>(mu_.size());
  cg_last_iterations_ = 0;
  cg_last_residual_ = std::numeric_limits<double>::infinity();
  if (b.size() != n || !b.allFinite()) return false;
  if (x.size() != n || !x.allFinite()) x = Eigen::VectorXd::Zero(n);
  // M⁻¹ by blocks.
  const Eigen::LLT<Eigen::Matrix3d> Lr(info_.pose());
  if (Lr.info() != Eigen::Success) return false;
  const Eigen::Matrix3d Mr_inv = Lr.solve(Eigen::Matrix3d::Identity());
  cg_minv_.resize(N);
  for (std::uint32_t i = 0; i < N; ++i) {
    const Eigen::LLT<MatD> Li(info_.diag(i));
    if (Li.info() != Eigen::Success) return false;
    cg_minv_[i] = Li.solve(MatD::Identity());
  }
  auto precondition = [&](const Eigen::VectorXd& r, Eigen::VectorXd& z) {
    z.resize(n);
    z.head<3>() = Mr_inv * r.head<3>();
    for (std::uint32_t i = 0; i < N; ++i) {
      const auto o = static_cast<Eigen::Index>(Info::offset(i));
      z.segment<D>(o) = cg_minv_[i] * r.segment<D>(o);
    }
  };
  Eigen::VectorXd& r = cg_r_;
  Eigen::VectorXd& z = cg_z_;
  Eigen::VectorXd& p = cg_p_;
  Eigen::VectorXd& q = cg_q_;
  const double b_norm = b.norm();
  if (b_norm == 0.0) {  // Ω PD: μ = 0
    x.setZero();
    cg_last_residual_ = 0.0;
    return true;
  }
  const double threshold = opt_.exact_cg_tolerance * b_norm;
  const int max_it = opt_.exact_cg_max_iterations > 0 ? opt_.exact_cg_max_iterations : static_cast<int>(n);
  info_.multiply(x, q);
  r = b - q;
  double r_norm = r.norm();
  int it = 0;
  while (r_norm > threshold && it < max_it) {
    // (Re)start from the true residual r.
    precondition(r, z);
    p = z;
    double rz = r.dot(z);
    while (it < max_it) {
      info_.multiply(p, q);
      const double pq = p.dot(q);
      if (!(pq > 0.0) || !std::isfinite(pq)) return false;  // breakdown: Ω not positive definite
      const double alpha = rz / pq;
      x.noalias() += alpha * p;
      r.noalias() -= alpha * q;
      ++it;
      if (r.norm() <= threshold) break;  // the recursive residual: verified below
      precondition(r, z);
      const double rz_next = r.dot(z);
      if (!std::isfinite(rz_next)) return false;
      p = z + (rz_next / rz) * p;
      rz = rz_next;
    }
    info_.multiply(x, q);
    r = b - q;
    r_norm = r.norm();
    if (!std::isfinite(r_norm)) return false;
  }
  cg_last_iterations_ = it;
  cg_last_residual_ = r_norm / b_norm;
  return r_norm <= threshold && x.allFinite();
}

/// μ_θ to (-π, π], shifting ξ by Ω e_θ Δ (pose column: pose and active landmarks) so that the mean
/// encoded by (Ω, ξ) moves with it.
template <int D>
void SeifCore<D>::wrap_heading() {
  const double w = core::wrap_angle(mu_r_(2));
  if (w == mu_r_(2)) return;
  const double d = w - mu_r_(2);
  xi_r_ += info_.pose().col(2) * d;
  for (std::size_t s = 0; s < info_.num_pose_links(); ++s)
    xi_[info_.pose_link_landmark(s)] += info_.pose_link(s).row(2).transpose() * d;
  mu_r_(2) = w;
}

// Coordinate descent (PR table 12.5): μ_i = Ω_ii⁻¹ (ξ_i − Σ_{k≠i} Ω_ik μ_k), over row i's non-zeros.
template <int D>
void SeifCore<D>::cd_pose() {
  const Eigen::Vector3d rhs = xi_r_ - info_.pose_off_diagonal_product(mu_);
  Eigen::LLT<Eigen::Matrix3d> llt(info_.pose());
  if (llt.info() != Eigen::Success) return;
  mu_r_ = llt.solve(rhs);
  wrap_heading();
}

template <int D>
void SeifCore<D>::cd_landmark(std::uint32_t i) {
  const VecD rhs = xi_[i] - info_.off_diagonal_product(i, mu_r_, mu_);
  Eigen::LLT<MatD> llt(info_.diag(i));
  if (llt.info() != Eigen::Success) return;
  mu_[i] = llt.solve(rhs);
  regrid(i);
}

/// Block coordinate descent with (pose, active landmarks) as one block: solve Ω_LL μ_L = ξ_L − Ω_L,P μ_P
/// (P: the passive landmarks linked to the active ones, at their current means).
template <int D>
void SeifCore<D>::solve_active_joint() {
  jset_.clear();
  for (std::size_t s = 0; s < info_.num_pose_links(); ++s) jset_.push_back(info_.pose_link_landmark(s));
  const Eigen::MatrixXd M = gather(jset_);
  Eigen::VectorXd b(M.rows());
  b.head<3>() = xi_r_;
  for (std::uint32_t a = 0; a < jset_.size(); ++a) scratch_pos_[jset_[a]] = a;
  for (std::uint32_t a = 0; a < jset_.size(); ++a) {
    const std::uint32_t i = jset_[a];
    VecD r = xi_[i];
    for (std::size_t k = 0; k < info_.degree(i); ++k) {
      const std::uint32_t j = info_.neighbor(i, k);
      if (scratch_pos_[j] == kNone) r.noalias() -= info_.link(i, k) * mu_[j];
    }
    b.segment<D>(3 + D * static_cast<Eigen::Index>(a)) = r;
  }
  for (std::uint32_t i : jset_) scratch_pos_[i] = kNone;
  Eigen::LLT<Eigen::MatrixXd> llt(M);
  if (llt.info() != Eigen::Success) return;
  const Eigen::VectorXd x = llt.solve(b);
  if (!x.allFinite()) return;
  mu_r_ = x.head<3>();
  for (std::uint32_t a = 0; a < jset_.size(); ++a) {
    mu_[jset_[a]] = x.segment<D>(3 + D * static_cast<Eigen::Index>(a));
    regrid(jset_[a]);
  }
  wrap_heading();
}

// ---- dense gathering of Ω over (pose, landmarks[0..]) ----
template <int D>
Eigen::MatrixXd SeifCore<D>::gather(const std::vector<std::uint32_t>& lms) const {
  const auto nL = static_cast<Eigen::Index>(3 + D * lms.size());
  Eigen::MatrixXd M = Eigen::MatrixXd::Zero(nL, nL);
  for (std::uint32_t a = 0; a < lms.size(); ++a) scratch_pos_[lms[a]] = a;
  M.topLeftCorner<3, 3>() = info_.pose();
  for (std::uint32_t a = 0; a < lms.size(); ++a) {
    const std::uint32_t i = lms[a];
    const Eigen::Index oa = 3 + D * a;
    M.template block<D, D>(oa, oa) = info_.diag(i);
    const std::uint32_t s = info_.pose_slot(i);
    if (s != kNone) {
      M.template block<3, D>(0, oa) = info_.pose_link(s);
      M.template block<D, 3>(oa, 0) = info_.pose_link(s).transpose();
    }
    for (std::size_t k = 0; k < info_.degree(i); ++k) {
      const std::uint32_t b = scratch_pos_[info_.neighbor(i, k)];
      if (b != kNone) M.template block<D, D>(oa, 3 + D * b) = info_.link(i, k);
    }
  }
  for (std::uint32_t i : lms) scratch_pos_[i] = kNone;
  return M;
}

// ---- covariance recovery: the pose's, and the landmarks' marginals ----
template <int D>
Eigen::Matrix3d SeifCore<D>::pose_covariance() const {
  if (cov_version_ == version_) return pose_cov_cache_;
  Eigen::Matrix3d P;
  if (opt_.pose_covariance == SeifOptions::PoseCovariance::kExact) {
    const Eigen::SparseMatrix<double> S = info_.to_sparse_lower();
    SparseLLT llt(S);
    Eigen::MatrixXd E = Eigen::MatrixXd::Zero(S.rows(), 3);
    E.topRows(3).setIdentity();
    if (llt.info() == Eigen::Success) {
      P = Eigen::MatrixXd(llt.solve(E)).topRows(3);
    } else {
      P = info_.pose().inverse();  // not PD (never expected): the pose's conditional covariance
    }
  } else {
    blanket_.clear();
    for (std::size_t s = 0; s < info_.num_pose_links(); ++s) blanket_.push_back(info_.pose_link_landmark(s));
    const Eigen::MatrixXd M = gather(blanket_);
    Eigen::LLT<Eigen::MatrixXd> llt(M);
    Eigen::MatrixXd E = Eigen::MatrixXd::Zero(M.rows(), 3);
    E.topRows(3).setIdentity();
    P = Eigen::MatrixXd(llt.solve(E)).topRows(3);
  }
  pose_cov_cache_ = 0.5 * (P + P.transpose());
  cov_version_ = version_;
  return pose_cov_cache_;
}

template <int D>
std::optional<LandmarkEstimate> SeifCore<D>::landmark(std::uint64_t id) const {
  const auto it = index_.find(id);
  if (it == index_.end()) return std::nullopt;
  const std::uint32_t i = it->second;
  LandmarkEstimate e = estimate_base(i);
  e.mean = mu_[i];
  e.covariance = blanket_joint(i).template bottomRightCorner<D, D>();
  return e;
}

template <int D>
std::vector<LandmarkEstimate> SeifCore<D>::landmarks() const {
  std::vector<LandmarkEstimate> out;
  if (mu_.empty()) return out;
  // Exact covariances need the factorization anyway; the means alone come from CG on a large state.
  const bool want_cov = mu_.size() <= static_cast<std::size_t>(opt_.exact_map_covariance_max);
  const Eigen::VectorXd b = full_xi();
  Eigen::VectorXd x;
  bool ok = !want_cov && solve_cg(b, &x);
  Eigen::SparseMatrix<double> S;
  SparseLLT llt;
  bool factored = false;
  if (!ok) {
    S = info_.to_sparse_lower();
    llt.compute(S);
    ++exact_cholesky_;
    factored = ok = llt.info() == Eigen::Success;
    if (ok) x = llt.solve(b);
  }
  const bool exact_cov = factored && want_cov;
  out.reserve(mu_.size());
  Eigen::MatrixXd E;
  for (std::uint32_t i = 0; i < mu_.size(); ++i) {
    LandmarkEstimate e = estimate_base(i);
    const auto o = static_cast<Eigen::Index>(Info::offset(i));
    e.mean = ok ? VecX6(x.segment<D>(o)) : VecX6(mu_[i]);
    if (exact_cov) {
      E = Eigen::MatrixXd::Zero(S.rows(), D);
      E.middleRows(o, D).setIdentity();
      const Eigen::MatrixXd X = llt.solve(E);
      const MatD C = X.middleRows(o, D);
      e.covariance = 0.5 * (C + C.transpose());
    } else {
      e.covariance = blanket_joint(i).template bottomRightCorner<D, D>();
    }
    out.push_back(std::move(e));
  }
  return out;
}

/// The (pose, m_i) marginal covariance from the Markov blanket of m_i (PR §12.6): Ω restricted to
/// the pose, m_i and up to blanket_max landmarks linked to either (m_i's neighbours by link strength,
/// active ones first, then the pose's other active landmarks), inverted; the rest is conditioned on.
template <int D>
Eigen::Matrix<double, 3 + D, 3 + D> SeifCore<D>::blanket_joint(std::uint32_t i) const {
  blanket_.clear();
  blanket_.push_back(i);
  scratch_pos_[i] = 0;
  cand_.clear();
  // Candidates sorted by (active first, strongest link first, index).
  for (std::size_t k = 0; k < info_.degree(i); ++k) {
    const std::uint32_t j = info_.neighbor(i, k);
    cand_.emplace_back(info_.linked_to_pose(j) ? 0 : 1, -info_.link(i, k).norm(), j);
  }
  std::sort(cand_.begin(), cand_.end());
  const auto cap = static_cast<std::size_t>(opt_.blanket_max) + 1;
  for (const auto& c : cand_) {
    if (blanket_.size() >= cap) break;
    blanket_.push_back(std::get<2>(c));
    scratch_pos_[std::get<2>(c)] = 0;
  }
  if (blanket_.size() < cap) {
    cand_.clear();
    for (std::size_t s = 0; s < info_.num_pose_links(); ++s) {
      const std::uint32_t j = info_.pose_link_landmark(s);
      if (scratch_pos_[j] == kNone) cand_.emplace_back(0, -info_.pose_link(s).norm(), j);
    }
    std::sort(cand_.begin(), cand_.end());
    for (const auto& c : cand_) {
      if (blanket_.size() >= cap) break;
      blanket_.push_back(std::get<2>(c));
    }
  }
  for (std::uint32_t j : blanket_) scratch_pos_[j] = kNone;
  const Eigen::MatrixXd M = gather(blanket_);
  Eigen::LLT<Eigen::MatrixXd> llt(M);
  Eigen::MatrixXd E = Eigen::MatrixXd::Zero(M.rows(), 3 + D);
  E.topLeftCorner(3 + D, 3 + D).setIdentity();
  const Eigen::MatrixXd X = llt.solve(E);
  Eigen::Matrix<double, 3 + D, 3 + D> J = X.topRows(3 + D);
  return 0.5 * (J + J.transpose());
}

// The members defined here, for every landmark block size (seif_impl.hpp).
#define DVSLAM_SEIF_RECOVERY_MEMBERS(D)                                                  \
  template void SeifCore<D>::recover_mean_amortized(int, int);                           \
  template void SeifCore<D>::recover_active_joint();                                     \
  template bool SeifCore<D>::recover_mean_exact();                                       \
  template bool SeifCore<D>::solve_exact(Eigen::VectorXd*) const;                        \
  template bool SeifCore<D>::solve_cg(const Eigen::VectorXd&, Eigen::VectorXd*) const;   \
  template bool SeifCore<D>::pcg(const Eigen::VectorXd&, Eigen::VectorXd&) const;        \
  template void SeifCore<D>::wrap_heading();                                             \
  template void SeifCore<D>::cd_pose();                                                  \
  template void SeifCore<D>::cd_landmark(std::uint32_t);                                 \
  template void SeifCore<D>::solve_active_joint();                                       \
  template Eigen::MatrixXd SeifCore<D>::gather(const std::vector<std::uint32_t>&) const; \
  template Eigen::Matrix3d SeifCore<D>::pose_covariance() const;                         \
  template std::optional<LandmarkEstimate> SeifCore<D>::landmark(std::uint64_t) const;   \
  template std::vector<LandmarkEstimate> SeifCore<D>::landmarks() const;                 \
  template Eigen::Matrix<double, 3 + D, 3 + D> SeifCore<D>::blanket_joint(std::uint32_t) const;
DVSLAM_SEIF_FOR_EACH_D(DVSLAM_SEIF_RECOVERY_MEMBERS)
#undef DVSLAM_SEIF_RECOVERY_MEMBERS

}  // namespace dvslam::estimation::seif_detail
