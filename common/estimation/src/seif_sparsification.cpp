#include "seif_impl.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <utility>
#include <vector>

#include "information_common.hpp"

namespace dvslam::estimation::seif_detail {

// ---------------------------------------------------------------------------------------------------
// Sparsification: PR's (table 12.4) and the ESEIF's relocalization (seif_impl.hpp).
// ---------------------------------------------------------------------------------------------------

// ---- sparsification (§5.4, PR table 12.4) ----
template <int D>
void SeifCore<D>::sparsify(const std::vector<std::uint64_t>& ids) {
  std::vector<std::uint32_t> m0;
  for (std::uint64_t id : ids) {
    const auto it = index_.find(id);
    if (it == index_.end() || !info_.linked_to_pose(it->second)) continue;
    if (std::find(m0.begin(), m0.end(), it->second) == m0.end()) m0.push_back(it->second);
  }
  if (!m0.empty()) sparsify_indices(m0);
  touch();
}

/// PR table 12.4 on the landmarks beyond max_active.
template <int D>
void SeifCore<D>::sparsify_pr() {
  // Which active landmarks to deactivate: by default the least recently observed, and among those
  // last observed in the same step (e.g. more landmarks in view than A) the most weakly linked to
  // the pose: the normalized link ‖L_r⁻¹ Ω_ri L_i⁻ᵀ‖_F² (Ω_rr = L_r L_rᵀ, Ω_ii = L_i L_iᵀ; the squared
  // partial correlation of pose and landmark), whose removal discards the least information.
  const std::size_t na = info_.num_pose_links();
  const Eigen::LLT<Eigen::Matrix3d> Lr(info_.pose());
  strength_.resize(na);
  for (std::size_t t = 0; t < na; ++t) {
    const Eigen::LLT<MatD> Li(info_.diag(info_.pose_link_landmark(t)));
    const Mat3D C = Lr.matrixL().solve(info_.pose_link(t));
    strength_[t] = Eigen::Matrix<double, D, 3>(Li.matrixL().solve(C.transpose())).squaredNorm();
  }
  order_.resize(na);
  std::iota(order_.begin(), order_.end(), 0u);
  const bool weakest_only = opt_.deactivation == SeifOptions::Deactivation::kWeakest;
  std::stable_sort(order_.begin(), order_.end(), [&](std::uint32_t a, std::uint32_t b) {
    const auto la = meta_[info_.pose_link_landmark(a)].last_seen, lb = meta_[info_.pose_link_landmark(b)].last_seen;
    if (weakest_only || la == lb) return strength_[a] < strength_[b];
    return la < lb;
  });
  std::vector<std::uint32_t> m0;
  m0.reserve(na - static_cast<std::size_t>(opt_.max_active));
  for (std::size_t k = 0; k < na - static_cast<std::size_t>(opt_.max_active); ++k)
    m0.push_back(info_.pose_link_landmark(order_[k]));
  sparsify_indices(m0);
}

/// Sparsification of the active landmarks m0 (PR table 12.4) over L = (x, m⁺, m⁰):
///   Ω̃ = Ω − Ω⁰ S_m0 (S_m0ᵀ Ω⁰ S_m0)⁻¹ S_m0ᵀ Ω⁰ + Ω⁰ S_x,m0 (S_x,m0ᵀ Ω⁰ S_x,m0)⁻¹ S_x,m0ᵀ Ω⁰
///         − Ω S_x (S_xᵀ Ω S_x)⁻¹ S_xᵀ Ω,      ξ̃ = ξ + (Ω̃ − Ω) μ,
/// with Ω⁰ = Ω restricted to L (m⁻ = 0). All three terms live in L because the pose is linked only to
/// active landmarks: O((A + |m0|)²) blocks, independent of N. The result has Ω̃_x,m0 = 0 exactly.
template <int D>
void SeifCore<D>::sparsify_indices(const std::vector<std::uint32_t>& m0) {
  lset_.clear();
  for (std::size_t s = 0; s < info_.num_pose_links(); ++s) {
    const std::uint32_t i = info_.pose_link_landmark(s);
    if (std::find(m0.begin(), m0.end(), i) == m0.end()) lset_.push_back(i);
  }
  const std::size_t n_plus = lset_.size();
  for (std::uint32_t i : m0) lset_.push_back(i);
  const Eigen::MatrixXd Om = gather(lset_);
  const Eigen::Index nL = Om.rows();
  const Eigen::Index o0 = 3 + D * static_cast<Eigen::Index>(n_plus);
  const Eigen::Index n0 = nL - o0;

  // T3 = Ω_{L,x} Ω_xx⁻¹ Ω_{x,L}
  Eigen::LLT<Eigen::Matrix3d> llt_x(Om.topLeftCorner<3, 3>());
  const Eigen::MatrixXd Cx = Om.leftCols(3);
  const Eigen::MatrixXd T3 = Cx * llt_x.solve(Cx.transpose());
  // T1 = Ω⁰_{L,m0} (Ω_m0m0)⁻¹ Ω⁰_{m0,L}
  const Eigen::MatrixXd C0 = Om.rightCols(n0);
  Eigen::LLT<Eigen::MatrixXd> llt_0(Om.bottomRightCorner(n0, n0));
  const Eigen::MatrixXd T1 = C0 * llt_0.solve(C0.transpose());
  // T2 = Ω⁰_{L,(x,m0)} (Ω_(x,m0)(x,m0))⁻¹ Ω⁰_{(x,m0),L}
  Eigen::MatrixXd Cx0(nL, 3 + n0);
  Cx0 << Cx, C0;
  Eigen::MatrixXd Bx0(3 + n0, 3 + n0);
  Bx0 << Om.topLeftCorner(3, 3), Om.topRightCorner(3, n0), Om.bottomLeftCorner(n0, 3), Om.bottomRightCorner(n0, n0);
  Eigen::LLT<Eigen::MatrixXd> llt_x0(Bx0);
  if (llt_x.info() != Eigen::Success || llt_0.info() != Eigen::Success || llt_x0.info() != Eigen::Success) return;
  const Eigen::MatrixXd T2 = Cx0 * llt_x0.solve(Cx0.transpose());
  Eigen::MatrixXd Delta = T2 - T1 - T3;  // Ω̃ − Ω over L
  Delta = (0.5 * (Delta + Delta.transpose())).eval();

  // ξ̃ = ξ + (Ω̃ − Ω) μ
  Eigen::VectorXd muL(nL);
  muL.head<3>() = mu_r_;
  for (std::size_t a = 0; a < lset_.size(); ++a) muL.segment<D>(3 + D * static_cast<Eigen::Index>(a)) = mu_[lset_[a]];
  const Eigen::VectorXd dxi = Delta * muL;
  xi_r_ += dxi.head<3>();
  for (std::size_t a = 0; a < lset_.size(); ++a)
    xi_[lset_[a]] += dxi.segment<D>(3 + D * static_cast<Eigen::Index>(a));

  // Ω̃: pose block, pose links of m⁺, no pose link for m⁰, landmark blocks over L.
  info_.pose() += Delta.topLeftCorner<3, 3>();
  info_.pose() = (0.5 * (info_.pose() + info_.pose().transpose())).eval();
  for (std::size_t a = 0; a < lset_.size(); ++a) {
    const std::uint32_t i = lset_[a];
    const Eigen::Index oa = 3 + D * static_cast<Eigen::Index>(a);
    if (a < n_plus) info_.pose_link(info_.pose_slot(i)) += Delta.template block<3, D>(0, oa);
    MatD& Dii = info_.diag(i);
    Dii += Delta.template block<D, D>(oa, oa);
    for (std::size_t b = a + 1; b < lset_.size(); ++b)
      info_.add_link(i, lset_[b], Delta.template block<D, D>(oa, 3 + D * static_cast<Eigen::Index>(b)));
  }
  for (std::uint32_t i : m0) info_.unlink_pose(i);
  sparsifications_ += m0.size();
}

// ---- ESEIF sparsification (Walter, Eustice, Leonard 2007) ----
/// The observations to hold out for a relocalization when this step would leave more than max_active
/// landmarks active: up to relocation_landmarks observations of distinct landmarks already in the
/// map, the most often observed first. Empty (no sparsification) below the bound or with fewer than 2.
template <int D>
std::vector<std::size_t> SeifCore<D>::relocation_candidates(const std::vector<Observation>& observations,
                                                            const std::vector<Assigned>& assigned) const {
  std::size_t active = info_.num_pose_links();
  std::vector<std::uint32_t> seen;
  std::vector<std::pair<std::size_t, std::size_t>> cand;  // (−observations, k) of distinct known landmarks
  for (std::size_t k = 0; k < observations.size(); ++k) {
    if (!detail::observation_ok(observations[k], model_.z_dim())) continue;
    const std::uint32_t i = assigned[k].index;
    if (i == kNone) {
      ++active;  // a new landmark starts active
      continue;
    }
    if (std::find(seen.begin(), seen.end(), i) != seen.end()) continue;
    seen.push_back(i);
    if (!info_.linked_to_pose(i)) ++active;
    cand.emplace_back(std::numeric_limits<std::size_t>::max() - meta_[i].observations, k);
  }
  if (active <= static_cast<std::size_t>(opt_.max_active) || cand.size() < 2) return {};
  std::sort(cand.begin(), cand.end());
  std::vector<std::size_t> held;
  const auto cap = static_cast<std::size_t>(std::min(opt_.relocation_landmarks, opt_.max_active));
  for (std::size_t c = 0; c < cand.size() && held.size() < cap; ++c)
    held.push_back(cand[c].second);
  return held;
}

/// The held-out observations: gated (as observe_impl), then — if together they determine the pose —
/// the pose is marginalized out and put back from them alone; otherwise they update the filter as usual.
template <int D>
void SeifCore<D>::relocate(const std::vector<Observation>& observations, const std::vector<Assigned>& assigned,
                           const std::vector<std::size_t>& held, UpdateReport* rep) {
  struct Use {
    std::size_t k;
    std::uint32_t i;
    double d2;
    MatX3 H_r;
    MatX6 H_m;
    VecX6 e;
  };
  std::vector<Use> use;
  Eigen::Matrix3d Jr = Eigen::Matrix3d::Zero();  // Σ H_rᵀ R⁻¹ H_r: the relocalized pose's information
  for (std::size_t k : held) {
    const Observation& obs = observations[k];
    Use u{k, assigned[k].index, assigned[k].mahalanobis2, {}, {}, {}};
    if (!info_.linked_to_pose(u.i) && !exact_) cd_landmark(u.i);
    MatX6 Rinv;
    if (!linearize(obs, u.i, &u.H_r, &u.H_m, &u.e) || !detail::invert_spd(obs.R, Rinv)) {
      ++rep->rejected;
      continue;
    }
    if (obs.landmark_id != 0 && (opt_.nis || common_.gate_known_ids)) {
      const auto inn = innovation_from(obs, u.i, u.H_r, u.H_m, u.e);
      if (!inn || (common_.gate_known_ids && inn->mahalanobis2 >= gate_)) {
        ++rep->rejected;
        continue;
      }
      u.d2 = inn->mahalanobis2;
    }
    Jr += u.H_r.transpose() * Rinv * u.H_r;
    use.push_back(std::move(u));
  }
  // Does the relocalization determine the pose? (relative to the information it replaces)
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(0.5 * (Jr + Jr.transpose()), Eigen::EigenvaluesOnly);
  const bool determined = use.size() >= 2 && es.eigenvalues()(0) > 1e-9 * std::max(1.0, es.eigenvalues()(2));
  if (!determined || !marginalize_pose()) {
    for (const Use& u : use) rep->associated_ids[u.k] = observe_impl(observations[u.k], assigned[u.k], rep);
    return;
  }
  for (const Use& u : use) {
    information_update(observations[u.k], u.i, u.H_r, u.H_m, u.e);
    ++meta_[u.i].observations;
    meta_[u.i].last_seen = step_;
    ++rep->updates;
    if (std::isfinite(u.d2)) rep->nis_sum += u.d2;
    rep->associated_ids[u.k] = meta_[u.i].id;
  }
  ++relocations_;
  if (exact_) {
    recover_mean_exact();
  } else {
    solve_active_joint();
  }
}

/// Marginalizes the pose out of (Ω, ξ) exactly: Ω_aa' −= Ω_ar Ω_rr⁻¹ Ω_ra', ξ_a −= Ω_ar Ω_rr⁻¹ ξ_r over
/// the active landmarks a, a' (the Schur complement; they become linked to each other), then the pose
/// has no information and no links (its mean μ_r stays the linearization point). False when Ω_rr is
/// not PD (nothing changed).
template <int D>
bool SeifCore<D>::marginalize_pose() {
  const Eigen::LLT<Eigen::Matrix3d> llt(info_.pose());
  if (llt.info() != Eigen::Success) return false;
  const Eigen::Matrix3d Rinv = llt.solve(Eigen::Matrix3d::Identity());
  const Eigen::Vector3d g = Rinv * xi_r_;
  const std::size_t na = info_.num_pose_links();
  jset_.resize(na);
  phi_.resize(na);
  for (std::size_t s = 0; s < na; ++s) {
    jset_[s] = info_.pose_link_landmark(s);
    phi_[s] = info_.pose_link(s);
  }
  for (std::size_t s = 0; s < na; ++s) {
    const std::uint32_t i = jset_[s];
    const Eigen::Matrix<double, D, 3> T = phi_[s].transpose() * Rinv;
    const MatD Dii = T * phi_[s];
    info_.diag(i) -= 0.5 * (Dii + Dii.transpose());
    xi_[i].noalias() -= phi_[s].transpose() * g;
    for (std::size_t t = s + 1; t < na; ++t) info_.add_link(i, jset_[t], -(T * phi_[t]));
  }
  for (std::uint32_t i : jset_) info_.unlink_pose(i);
  info_.pose().setZero();
  xi_r_.setZero();
  sparsifications_ += na;
  return true;
}

// The members defined here, for every landmark block size (seif_impl.hpp).
#define DVSLAM_SEIF_SPARSIFICATION_MEMBERS(D)                                                               \
  template void SeifCore<D>::sparsify(const std::vector<std::uint64_t>&);                                   \
  template void SeifCore<D>::sparsify_pr();                                                                 \
  template void SeifCore<D>::sparsify_indices(const std::vector<std::uint32_t>&);                           \
  template std::vector<std::size_t> SeifCore<D>::relocation_candidates(const std::vector<Observation>&,     \
                                                                       const std::vector<Assigned>&) const; \
  template void SeifCore<D>::relocate(const std::vector<Observation>&, const std::vector<Assigned>&,        \
                                      const std::vector<std::size_t>&, UpdateReport*);                      \
  template bool SeifCore<D>::marginalize_pose();
DVSLAM_SEIF_FOR_EACH_D(DVSLAM_SEIF_SPARSIFICATION_MEMBERS)
#undef DVSLAM_SEIF_SPARSIFICATION_MEMBERS

}  // namespace dvslam::estimation::seif_detail
