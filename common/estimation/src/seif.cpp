#include "dvslam/estimation/seif.hpp"

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "dvslam/estimation/chi2.hpp"
#include "dvslam/estimation/eif.hpp"
#include "information_common.hpp"
#include "seif_impl.hpp"

namespace dvslam::estimation {

// ---------------------------------------------------------------------------------------------------
// Options
// ---------------------------------------------------------------------------------------------------
// ---------------------------------------------------------------------------------------------------
// The filter: lifecycle, motion and measurement updates, augmentation, archiving (seif_impl.hpp).
// ---------------------------------------------------------------------------------------------------
namespace seif_detail {

template <int D>
SeifCore<D>::SeifCore(const FilterOptions& common, const SeifOptions& opt, const MeasurementModel& model)
    : common_(common),
      opt_(opt),
      model_(model),
      motion_(common.motion),
      gate_(chi2_quantile(common.association_gate_probability, model.z_dim())),
      exact_(opt.mean_recovery == SeifOptions::MeanRecovery::kExact),
      joint_(opt.recovery_block == SeifOptions::RecoveryBlock::kJoint),
      eseif_(opt.sparsification == SeifOptions::Sparsification::kEseif),
      refine_(opt.refine) {
  initialize(core::Pose2{}, Eigen::Matrix3d::Identity() * 1e-6);
}

// ---- lifecycle ----
template <int D>
void SeifCore<D>::initialize(const core::Pose2& r0, const Eigen::Matrix3d& P0) {
  Eigen::Matrix3d Om;
  if (!detail::invert_spd(Eigen::Matrix3d(0.5 * (P0 + P0.transpose())), Om))
    throw std::invalid_argument("Seif::initialize: P0 is not symmetric positive definite");
  info_.clear();
  info_.pose() = Om;
  mu_r_ = r0.vector();
  mu_r_(2) = core::wrap_angle(mu_r_(2));
  xi_r_ = Om * mu_r_;
  mu_.clear();
  xi_.clear();
  meta_.clear();
  index_.clear();
  grid_.clear();
  scratch_pos_.clear();
  next_auto_id_ = common_.auto_id_base;
  step_ = 0;
  cursor_ = 0;
  sparsifications_ = 0;
  touch();
}

// ---- motion update (§5.4, PR table 12.2): O(A²) ----
template <int D>
void SeifCore<D>::predict(const Control& u) {
  if (!(u.dt > 0.0) || !std::isfinite(u.v) || !std::isfinite(u.w) || !std::isfinite(u.vy) || !(u.var_vy >= 0.0) || !u.M.allFinite()) return;
  Eigen::Matrix3d F_r;
  Eigen::Matrix<double, 3, 2> F_u;
  const core::Pose2 r1 = motion_.predict(pose(), u, &F_r, &F_u);
  const Eigen::Matrix3d Q = motion_.process_noise(F_u, u, pose().theta);
  // f(μ_r) on the same branch of θ as μ_r (the wrap is applied to μ and ξ together below).
  Eigen::Vector3d f = r1.vector();
  f(2) = mu_r_(2) + core::wrap_angle(r1.theta - mu_r_(2));
  const Eigen::Vector3d b = f - F_r * mu_r_;  // r' = F_r r + b (the linearized motion)
  const Eigen::Matrix3d A = F_r.inverse();    // I + Ψ restricted to the pose block
  const std::size_t na = info_.num_pose_links();

  // Φ = (I+Ψ)ᵀ Ω (I+Ψ): only Φ_rr and Φ_ri (i active) differ from Ω.
  const Eigen::Matrix3d Phi_rr = A.transpose() * info_.pose() * A;
  phi_.resize(na);
  for (std::size_t s = 0; s < na; ++s) phi_[s] = A.transpose() * info_.pose_link(s);
  // W = (Q⁻¹ + F_x Φ F_xᵀ)⁻¹ — Q⁻¹ here, not R⁻¹ (§5.4 pitfall); κ = Φ F_xᵀ W F_x Φ.
  const Eigen::Matrix3d W = detail::motion_gain(Q, Phi_rr);

  // ξ̄ = Ω̄ G μ* + Ω̄ F_xᵀ b, with Ω̄ G Ω⁻¹ = (I − Φ F_xᵀ W F_x)(I + Ψ)ᵀ: this uses ξ itself (not the
  // approximate μ of the landmarks), so the motion update is exact for the linearized model. With an
  // exact μ it equals PR's ξ + (λ − κ) μ + Ω̄ F_xᵀ δ.
  const Eigen::Vector3d xr1 = A.transpose() * xi_r_;
  const Eigen::Vector3d w = W * xr1;
  xi_r_ = xr1 - Phi_rr * w;
  for (std::size_t s = 0; s < na; ++s) xi_[info_.pose_link_landmark(s)].noalias() -= phi_[s].transpose() * w;

  // Ω̄ = Φ − κ over the pose and the active landmarks.
  const Eigen::Matrix3d Om_rr = Phi_rr - Phi_rr * W * Phi_rr;
  info_.pose() = 0.5 * (Om_rr + Om_rr.transpose());
  wphi_.resize(na);
  for (std::size_t s = 0; s < na; ++s) wphi_[s] = W * phi_[s];
  for (std::size_t s = 0; s < na; ++s) {
    const std::uint32_t i = info_.pose_link_landmark(s);
    const MatD Kii = phi_[s].transpose() * wphi_[s];
    MatD& Dii = info_.diag(i);
    Dii -= 0.5 * (Kii + Kii.transpose());
    for (std::size_t t = s + 1; t < na; ++t)
      info_.add_link(i, info_.pose_link_landmark(t), -(phi_[s].transpose() * wphi_[t]));
    info_.pose_link(s) = phi_[s] - Phi_rr * wphi_[s];
  }
  // + Ω̄ F_xᵀ b.
  xi_r_.noalias() += info_.pose() * b;
  for (std::size_t s = 0; s < na; ++s)
    xi_[info_.pose_link_landmark(s)].noalias() += info_.pose_link(s).transpose() * b;
  mu_r_ = f;
  wrap_heading();
  touch();
}

// ---- one time step of observations ----
template <int D>
UpdateReport SeifCore<D>::update(const std::vector<Observation>& observations) {
  UpdateReport rep;
  rep.associated_ids.assign(observations.size(), 0);
  ++step_;
  if (!exact_) recover_mean_amortized(opt_.recovery_sweeps, opt_.recovery_batch);
  // Id-less observations are associated against the map before this frame's updates (like the
  // covariance filters), then everything is processed sequentially.
  const std::vector<Assigned> assigned = associate_frame(observations);
  // ESEIF: the observations held out of this step's updates to relocalize the pose (none: no
  // sparsification this step).
  const std::vector<std::size_t> held =
      opt_.sparsify && eseif_ ? relocation_candidates(observations, assigned) : std::vector<std::size_t>{};
  for (std::size_t k = 0; k < observations.size(); ++k)
    if (std::find(held.begin(), held.end(), k) == held.end())
      rep.associated_ids[k] = observe_impl(observations[k], assigned[k], &rep);
  if (!held.empty()) {
    relocate(observations, assigned, held, &rep);
  } else if (opt_.sparsify && !eseif_ && info_.num_pose_links() > static_cast<std::size_t>(opt_.max_active)) {
    sparsify_pr();
  }
  touch();
  return rep;
}

template <int D>
std::uint64_t SeifCore<D>::observe(const Observation& obs) {
  UpdateReport rep;
  const std::vector<Assigned> a = associate_frame({obs});
  const std::uint64_t id = observe_impl(obs, a[0], &rep);
  touch();
  return id;
}

// ---- measurement update ----
template <int D>
bool SeifCore<D>::linearize(const Observation& obs, std::uint32_t i, MatX3* H_r, MatX6* H_m, VecX6* e) const {
  const auto z_hat = model_.predict(pose(), VecX6(mu_[i]), H_r, H_m);
  if (!z_hat) return false;
  *e = model_.residual(obs.z, *z_hat);
  return e->allFinite();
}

/// Ω += Hᵀ R⁻¹ H, ξ += Hᵀ R⁻¹ (e + H μ̄) for an active landmark i (§5.4, note the + H μ̄).
template <int D>
bool SeifCore<D>::information_update(const Observation& obs, std::uint32_t i, const MatX3& H_r, const MatX6& H_m,
                                     const VecX6& e) {
  MatX6 Rinv;
  if (!detail::invert_spd(obs.R, Rinv)) return false;
  const Eigen::Matrix<double, Eigen::Dynamic, 3, 0, 6, 3> Hr = H_r;
  const Eigen::Matrix<double, Eigen::Dynamic, D, 0, 6, D> Hm = H_m;
  const VecX6 v = e + Hr * mu_r_ + Hm * mu_[i];
  const VecX6 Rv = Rinv * v;
  const Eigen::Matrix<double, 3, Eigen::Dynamic, 0, 3, 6> HrT_Rinv = Hr.transpose() * Rinv;
  const Eigen::Matrix<double, D, Eigen::Dynamic, 0, D, 6> HmT_Rinv = Hm.transpose() * Rinv;
  info_.pose() += HrT_Rinv * Hr;
  info_.pose_link(info_.link_pose(i)) += HrT_Rinv * Hm;
  info_.diag(i) += HmT_Rinv * Hm;
  xi_r_ += Hr.transpose() * Rv;
  xi_[i] += Hm.transpose() * Rv;
  return true;
}

/// Appends a landmark initialized from `obs` (§3.1 augmentation in information form, see eif.cpp).
template <int D>
bool SeifCore<D>::add_landmark(const Observation& obs, std::uint64_t id) {
  const auto init = model_.initialize(pose(), obs);
  if (!init || init->m.size() != D || !init->m.allFinite()) return false;
  MatX6 Ninv;
  if (!detail::augmentation_information(*init, obs.R, Ninv)) return false;
  const Eigen::Matrix<double, D, 3> G_r = init->G_r;
  const MatD Ni = Ninv;
  const VecD m0 = init->m;
  const VecD c = m0 - G_r * mu_r_;
  const Mat3D GtN = G_r.transpose() * Ni;
  const std::uint32_t i = info_.add_landmark();
  const std::uint32_t s = info_.link_pose(i);
  info_.pose() += GtN * G_r;
  info_.pose_link(s) = -GtN;
  info_.diag(i) = Ni;
  xi_r_ -= GtN * c;
  xi_.push_back(Ni * c);
  mu_.push_back(m0);
  Meta m;
  m.id = id;
  m.observations = 1;
  m.last_seen = step_;
  meta_.push_back(m);
  index_[id] = i;
  scratch_pos_.push_back(kNone);
  regrid(i);
  return true;
}

template <int D>
std::uint64_t SeifCore<D>::observe_impl(const Observation& obs, const Assigned& assigned, UpdateReport* rep) {
  if (!detail::observation_ok(obs, model_.z_dim())) {
    ++rep->rejected;
    return 0;
  }
  if (assigned.index == kNone) {
    // A new landmark (§6): the given id, or the next automatic one.
    const std::uint64_t id = obs.landmark_id != 0 ? obs.landmark_id : next_auto_id_;
    if (!add_landmark(obs, id)) {
      ++rep->rejected;
      return 0;
    }
    if (obs.landmark_id == 0) ++next_auto_id_;
    ++rep->new_landmarks;
    return id;
  }
  const std::uint32_t i = assigned.index;
  if (!info_.linked_to_pose(i)) {
    // (Re-)activation: refresh the possibly stale mean of a passive landmark before linearizing.
    info_.link_pose(i);
    if (!exact_) cd_landmark(i);
  }
  MatX3 H_r;
  MatX6 H_m;
  VecX6 e;
  if (!linearize(obs, i, &H_r, &H_m, &e)) {
    ++rep->rejected;
    return 0;
  }
  double d2 = assigned.mahalanobis2;
  const bool known = obs.landmark_id != 0;
  if (known && (opt_.nis || common_.gate_known_ids)) {
    const auto inn = innovation_from(obs, i, H_r, H_m, e);
    if (!inn || (common_.gate_known_ids && inn->mahalanobis2 >= gate_)) {
      ++rep->rejected;
      return 0;
    }
    d2 = inn->mahalanobis2;
  }
  if (!information_update(obs, i, H_r, H_m, e)) {
    ++rep->rejected;
    return 0;
  }
  ++meta_[i].observations;
  meta_[i].last_seen = step_;
  ++rep->updates;
  if (std::isfinite(d2)) rep->nis_sum += d2;
  if (exact_) {
    recover_mean_exact();
  } else if (refine_ == Refine::kCoordinate) {
    cd_landmark(i);
    cd_pose();
  } else if (refine_ == Refine::kJoint) {
    solve_active_joint();
  }
  return meta_[i].id;
}

// ---- archiving (the pipeline's active window) ----
/// nbr_ / nbr_blocks_ := b's landmark neighbours (those not `gone`) and Ω_{j,b} = Ω_{b,j}ᵀ (copied:
/// add_link grows the rows they come from).
template <int D>
void SeifCore<D>::gather_neighbours(std::uint32_t b, const std::vector<bool>* gone) {
  nbr_.clear();
  nbr_blocks_.clear();
  for (std::size_t k = 0; k < info_.degree(b); ++k) {
    const std::uint32_t j = info_.neighbor(b, k);
    if (gone && (*gone)[j]) continue;
    nbr_.push_back(j);
    nbr_blocks_.push_back(info_.link(b, k).transpose());
  }
}

/// The Schur update of b's neighbourhood (nbr_ and, if active, the pose) for marginalizing b with
/// K (Ω_bb⁻¹: removal; (Ω_bb + Q⁻¹)⁻¹: its random walk): Ω_ac −= Ω_ab K Ω_bc, ξ_a −= Ω_ab K ξ_b over
/// every pair of them (the neighbours become linked to each other and to the pose). b's own blocks
/// are the caller's.
template <int D>
void SeifCore<D>::schur_onto_neighbours(std::uint32_t b, const MatD& K, const VecD& Kxi) {
  for (std::size_t a = 0; a < nbr_.size(); ++a) {
    const MatD T = nbr_blocks_[a] * K;  // Ω_ab K
    const MatD Daa = T * nbr_blocks_[a].transpose();
    info_.diag(nbr_[a]) -= 0.5 * (Daa + Daa.transpose());
    xi_[nbr_[a]].noalias() -= nbr_blocks_[a] * Kxi;
    for (std::size_t c = a + 1; c < nbr_.size(); ++c) info_.add_link(nbr_[a], nbr_[c], -(T * nbr_blocks_[c].transpose()));
  }
  if (!info_.linked_to_pose(b)) return;
  const Mat3D Orb = info_.pose_link(info_.pose_slot(b));
  const Mat3D T = Orb * K;
  const Eigen::Matrix3d Drr = T * Orb.transpose();
  info_.pose() -= 0.5 * (Drr + Drr.transpose());
  xi_r_.noalias() -= Orb * Kxi;
  for (std::size_t a = 0; a < nbr_.size(); ++a) info_.pose_link(info_.link_pose(nbr_[a])) -= T * nbr_blocks_[a].transpose();
}

template <int D>
std::size_t SeifCore<D>::remove_landmarks(const std::vector<std::uint64_t>& ids) {
  std::vector<std::uint32_t> out;
  for (std::uint64_t id : ids) {
    const auto it = index_.find(id);
    if (it != index_.end() && std::find(out.begin(), out.end(), it->second) == out.end()) out.push_back(it->second);
  }
  if (out.empty()) return 0;
  std::vector<bool> gone(mu_.size(), false);
  std::size_t removed = 0;
  for (std::uint32_t b : out) {
    const Eigen::LLT<MatD> llt(info_.diag(b));
    if (llt.info() != Eigen::Success) continue;  // Ω not PD there (never expected): kept
    const MatD Binv = llt.solve(MatD::Identity());
    // An active landmark: the pose is one more neighbour. Its neighbours become linked to the pose
    // (active); the next update's sparsification brings the active set back to max_active.
    gather_neighbours(b, &gone);
    schur_onto_neighbours(b, Binv, Binv * xi_[b]);
    if (info_.linked_to_pose(b)) info_.unlink_pose(b);
    gone[b] = true;
    ++removed;
  }
  if (removed == 0) return 0;
  const std::vector<std::uint32_t> to = info_.remove_landmarks(gone);
  std::size_t n = 0, cursor = 0;
  for (std::uint32_t i = 0; i < to.size(); ++i) {
    if (to[i] == kNone) {
      index_.erase(meta_[i].id);
      continue;
    }
    if (i < cursor_) ++cursor;
    mu_[n] = mu_[i];
    xi_[n] = xi_[i];
    meta_[n] = meta_[i];
    index_[meta_[n].id] = static_cast<std::uint32_t>(n);
    ++n;
  }
  mu_.resize(n);
  xi_.resize(n);
  meta_.resize(n);
  cursor_ = cursor >= n ? 0 : cursor;
  rebuild_scratch_and_grid();
  touch();
  return removed;
}

template <int D>
bool SeifCore<D>::insert_landmark(const LandmarkEstimate& est) {
  if (est.id == 0 || index_.count(est.id) || est.kind != model_.landmark_kind() || est.mean.size() != D ||
      est.covariance.rows() < D || est.covariance.cols() < D || !est.mean.allFinite())
    return false;
  const MatD P = est.covariance.topLeftCorner(D, D);
  MatD Om;
  if (!P.allFinite() || !detail::invert_spd(MatD(0.5 * (P + P.transpose())), Om)) return false;
  const VecD m = est.mean.head(D);
  const std::uint32_t i = info_.add_landmark();
  info_.diag(i) = Om;
  xi_.push_back(Om * m);
  mu_.push_back(m);
  Meta meta;
  meta.id = est.id;
  meta.observations = est.observations;
  meta.last_seen = step_;
  meta_.push_back(meta);
  index_[est.id] = i;
  scratch_pos_.push_back(kNone);
  regrid(i);
  touch();
  return true;
}

template <int D>
bool SeifCore<D>::add_landmark_noise(std::uint64_t id, const MatX6& Qin) {
  const auto it = index_.find(id);
  if (it == index_.end() || Qin.rows() != D || Qin.cols() != D || !Qin.allFinite()) return false;
  const std::uint32_t b = it->second;
  const MatD Q = 0.5 * (MatD(Qin) + MatD(Qin).transpose());
  const Eigen::PartialPivLU<MatD> lu(MatD::Identity() + Q * info_.diag(b));
  const MatD G = lu.inverse();
  if (!G.allFinite()) return false;
  const MatD F = 0.5 * (G * Q + (G * Q).transpose());  // G Q = (Ω_bb + Q⁻¹)⁻¹, symmetric
  // The neighbours' part is the Schur update of marginalizing b with K = F = (Ω_bb + Q⁻¹)⁻¹; b's own
  // links scale: Ω_ab' = Ω_ab G (the (b, a) block becomes Gᵀ Ω_ba), Ω_rb' = Ω_rb G.
  gather_neighbours(b, nullptr);
  schur_onto_neighbours(b, F, F * xi_[b]);
  for (std::size_t a = 0; a < nbr_.size(); ++a)
    info_.add_link(b, nbr_[a], (G.transpose() - MatD::Identity()) * nbr_blocks_[a].transpose());
  if (info_.linked_to_pose(b)) info_.pose_link(info_.pose_slot(b)) = info_.pose_link(info_.pose_slot(b)) * G;
  const MatD Dbb = info_.diag(b) * G;
  info_.diag(b) = 0.5 * (Dbb + Dbb.transpose());
  xi_[b] = G.transpose() * xi_[b];
  touch();
  return true;
}

// The class (its members defined here, the vtable) for every landmark block size; the other members
// are instantiated in their own source files.
#define DVSLAM_SEIF_CLASS(D) template class SeifCore<D>;
DVSLAM_SEIF_FOR_EACH_D(DVSLAM_SEIF_CLASS)
#undef DVSLAM_SEIF_CLASS

}  // namespace seif_detail

using seif_detail::SeifCore;

// ---------------------------------------------------------------------------------------------------
// Seif: dispatch to the block size of the model.
// ---------------------------------------------------------------------------------------------------
Seif::Seif(std::shared_ptr<const MeasurementModel> model, FilterOptions common, SeifOptions options)
    : common_(std::move(common)), opt_(options), model_(std::move(model)) {
  if (!model_) throw std::invalid_argument("Seif: null measurement model");
  validate_filter_options(common_, "seif");
  opt_.validate();
  switch (model_->landmark_dim()) {
    case 2:
      impl_ = std::make_unique<SeifCore<2>>(common_, opt_, *model_);
      break;
    case 3:
      impl_ = std::make_unique<SeifCore<3>>(common_, opt_, *model_);
      break;
    case 6:
      impl_ = std::make_unique<SeifCore<6>>(common_, opt_, *model_);
      break;
    default:
      throw std::invalid_argument("Seif: unsupported landmark dimension " + std::to_string(model_->landmark_dim()));
  }
}
Seif::~Seif() = default;

void Seif::initialize(const core::Pose2& r0, const Eigen::Matrix3d& P0) { impl_->initialize(r0, P0); }
void Seif::predict(const Control& u) { impl_->predict(u); }
UpdateReport Seif::update(const std::vector<Observation>& observations) { return impl_->update(observations); }
core::Pose2 Seif::pose() const { return impl_->pose(); }
Eigen::Matrix3d Seif::pose_covariance() const { return impl_->pose_covariance(); }
std::size_t Seif::num_landmarks() const { return impl_->num_landmarks(); }
bool Seif::has_landmark(std::uint64_t id) const { return impl_->has_landmark(id); }
std::vector<std::uint64_t> Seif::landmark_ids() const { return impl_->landmark_ids(); }
std::optional<LandmarkEstimate> Seif::landmark(std::uint64_t id) const { return impl_->landmark(id); }
std::vector<LandmarkEstimate> Seif::landmarks() const { return impl_->landmarks(); }
std::optional<Innovation> Seif::innovation(const Observation& obs, std::uint64_t id) const {
  return impl_->innovation(obs, id);
}
FilterSnapshot Seif::snapshot() const { return impl_->snapshot(); }
void Seif::restore(const FilterSnapshot& snapshot) { impl_->restore(snapshot); }
bool Seif::recover_mean_exact() { return impl_->recover_mean_exact(); }
void Seif::recover_mean_amortized(int sweeps, int batch) { impl_->recover_mean_amortized(sweeps, batch); }
void Seif::recover_active_joint() { impl_->recover_active_joint(); }
std::uint64_t Seif::observe(const Observation& obs) { return impl_->observe(obs); }
void Seif::sparsify(const std::vector<std::uint64_t>& deactivate) { impl_->sparsify(deactivate); }
std::size_t Seif::remove_landmarks(const std::vector<std::uint64_t>& ids) {
  return opt_.archiving ? impl_->remove_landmarks(ids) : 0;
}
bool Seif::add_landmark_noise(std::uint64_t id, const MatX6& Q) {
  return opt_.landmark_noise && impl_->add_landmark_noise(id, Q);
}
bool Seif::insert_landmark(const LandmarkEstimate& landmark) {
  return opt_.archiving && impl_->insert_landmark(landmark);
}
std::vector<std::uint64_t> Seif::active_ids() const { return impl_->active_ids(); }
Eigen::SparseMatrix<double> Seif::information_matrix() const { return impl_->information_matrix(); }
Eigen::VectorXd Seif::information_vector() const { return impl_->information_vector(); }
Eigen::VectorXd Seif::mean_vector() const { return impl_->mean_vector(); }
SeifStats Seif::stats() const { return impl_->stats(); }

}  // namespace dvslam::estimation
