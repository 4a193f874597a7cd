#include "dvslam/estimation/covariance_filter.hpp"

#include <Eigen/Cholesky>
#include <cmath>
#include <stdexcept>

#include "dvslam/estimation/chi2.hpp"
#include "dvslam/estimation/data_association.hpp"

namespace dvslam::estimation {
namespace {

bool valid_observation(const Observation& obs, int m) {
  return obs.z.size() == m && obs.R.rows() == m && obs.R.cols() == m && obs.z.allFinite() && obs.R.allFinite();
}

}  // namespace

CovarianceSlamFilter::CovarianceSlamFilter(std::shared_ptr<const MeasurementModel> model, FilterOptions options)
    : model_(std::move(model)), opt_(options), motion_(options.motion), next_auto_id_(options.auto_id_base) {
  if (!model_) throw std::invalid_argument("CovarianceSlamFilter: no measurement model");
  validate_filter_options(opt_, "filter");
  models_by_kind_[static_cast<std::size_t>(model_->landmark_kind())] = model_;
  for (int m = 1; m <= 6; ++m) gate_[static_cast<std::size_t>(m)] = chi2_quantile(opt_.association_gate_probability, m);
  state_.reset(core::Pose2(), Eigen::Matrix3d::Zero());
}

void CovarianceSlamFilter::initialize(const core::Pose2& r0, const Eigen::Matrix3d& P0) {
  state_.reset(r0, P0);
  propagated_pose_ = state_.pose();
  time_ = 0.0;
  next_auto_id_ = opt_.auto_id_base;
}

void CovarianceSlamFilter::set_model_for_kind(std::shared_ptr<const MeasurementModel> model) {
  if (!model) return;
  models_by_kind_[static_cast<std::size_t>(model->landmark_kind())] = std::move(model);
}

const MeasurementModel* CovarianceSlamFilter::model_for(LandmarkKind kind) const {
  const auto k = static_cast<std::size_t>(kind);
  return k < models_by_kind_.size() ? models_by_kind_[k].get() : nullptr;
}

void CovarianceSlamFilter::predict(const Control& u) {
  // §2/§5.1: the mean goes through the non-linear model, F_r only propagates P.
  if (!(u.dt > 0.0) || !std::isfinite(u.dt) || !std::isfinite(u.v) || !std::isfinite(u.w) || !std::isfinite(u.vy) || !(u.var_vy >= 0.0) || !u.M.allFinite()) return;
  Eigen::Matrix3d F_r;
  Eigen::Matrix<double, 3, 2> F_u;
  const core::Pose2 r_new = motion_.predict(state_.pose(), u, &F_r, &F_u);
  if (opt_.first_estimate_jacobians) {
    // FEJ (Huang et al. 2010, eq. 27): the heading column from the propagated estimates,
    // J (p_k+1|k − p_k|k−1); without an update in between it is the standard column.
    F_r(0, 2) = -(r_new.y - propagated_pose_.y);
    F_r(1, 2) = r_new.x - propagated_pose_.x;
  }
  state_.apply_motion(r_new, F_r, motion_.process_noise(F_u, u, state_.pose().theta));
  propagated_pose_ = state_.pose();
  time_ += u.dt;
}

std::optional<VecX6> CovarianceSlamFilter::predict_at(int index, const core::Pose2& r, const VecX6& m, MatX3& H_r,
                                                        MatX6& H_m) const {
  const LandmarkSlot& s = state_.slot(index);
  const MeasurementModel* mdl = model_for(s.kind);
  if (!mdl) return std::nullopt;
  std::optional<VecX6> z_hat;
  if (opt_.first_estimate_jacobians && opt_.observability_constrained && s.first_estimate.size() == s.dim) {
    // OC: the Jacobians at (r, m), projected onto the nullspace of the first estimates.
    z_hat = mdl->predict(r, m, &H_r, &H_m);
    if (!z_hat) return std::nullopt;
    constrain_to_observability(propagated_pose_, s.kind, s.first_estimate, H_r, H_m);
  } else if (opt_.first_estimate_jacobians && s.first_estimate.size() == s.dim) {
    // FEJ: the prediction at (r, m), the Jacobians at the first estimates.
    z_hat = mdl->predict(r, m, nullptr, nullptr);
    if (!z_hat || !mdl->predict(propagated_pose_, s.first_estimate, &H_r, &H_m)) return std::nullopt;
  } else {
    z_hat = mdl->predict(r, m, &H_r, &H_m);
  }
  if (!z_hat || !z_hat->allFinite()) return std::nullopt;
  return z_hat;
}

bool CovarianceSlamFilter::linearize(int index, const Observation& obs, bool with_PHt, Linearization& lin) const {
  const LandmarkSlot& s = state_.slot(index);
  const MeasurementModel* mdl = model_for(s.kind);
  if (!mdl) return false;
  const int m = mdl->z_dim(), d = s.dim, off = s.offset;
  if (!valid_observation(obs, m)) return false;
  const std::optional<VecX6> z_hat = predict_at(index, state_.pose(), state_.landmark_mean(index), lin.H_r, lin.H_m);
  if (!z_hat) return false;
  lin.index = index;
  lin.z_hat = *z_hat;
  lin.e = mdl->residual(obs.z, lin.z_hat);
  const auto P = state_.P();
  if (with_PHt) {
    // P Hᵀ from the two non-zero blocks of H: O(n m).
    lin.PHt.noalias() = P.leftCols(3) * lin.H_r.transpose();
    lin.PHt.noalias() += P.middleCols(off, d) * lin.H_m.transpose();
    lin.HPHt = lin.H_r * lin.PHt.topRows(3) + lin.H_m * lin.PHt.middleRows(off, d);
  } else {
    const MatX6 P_rm = P.block(0, off, 3, d);
    lin.HPHt = lin.H_r * P.topLeftCorner(3, 3) * lin.H_r.transpose() + lin.H_r * P_rm * lin.H_m.transpose() +
               lin.H_m * P_rm.transpose() * lin.H_r.transpose() + lin.H_m * P.block(off, off, d, d) * lin.H_m.transpose();
  }
  lin.HPHt = (0.5 * (lin.HPHt + lin.HPHt.transpose())).eval();
  lin.S = lin.HPHt + 0.5 * (obs.R + obs.R.transpose());
  Eigen::LDLT<MatX6> ldlt(lin.S);
  if (ldlt.info() != Eigen::Success || !(ldlt.vectorD().array() > 0.0).all()) return false;
  lin.mahalanobis2 = lin.e.dot(ldlt.solve(lin.e));
  return std::isfinite(lin.mahalanobis2);
}

std::optional<Innovation> CovarianceSlamFilter::innovation(const Observation& obs, std::uint64_t id) const {
  const int index = state_.find(id);
  if (index < 0) return std::nullopt;
  Linearization lin;
  if (!linearize(index, obs, false, lin)) return std::nullopt;
  return Innovation{lin.e, lin.S, lin.mahalanobis2};
}

UpdateReport CovarianceSlamFilter::update(const std::vector<Observation>& observations) {
  UpdateReport report;
  report.associated_ids.assign(observations.size(), 0);
  // Association of the id-less observations against the map before this frame's updates (§5.1).
  std::vector<std::uint64_t> ids(observations.size(), 0);
  std::vector<bool> known(observations.size(), false);
  std::vector<Observation> unknown;
  std::vector<std::size_t> unknown_index;
  for (std::size_t i = 0; i < observations.size(); ++i) {
    if (observations[i].landmark_id != 0) {
      ids[i] = observations[i].landmark_id;
      known[i] = true;
    } else {
      unknown.push_back(observations[i]);
      unknown_index.push_back(i);
    }
  }
  if (!unknown.empty()) {
    const auto assoc = associate_nearest_neighbour(*this, unknown, opt_.association_gate_probability);
    for (std::size_t k = 0; k < assoc.size(); ++k) ids[unknown_index[k]] = assoc[k].landmark_id;
  }

  // Sequential processing, one landmark at a time (§5, the paper's steps 3-19).
  const int m_model = model_->z_dim();
  for (std::size_t i = 0; i < observations.size(); ++i) {
    const Observation& obs = observations[i];
    std::uint64_t id = ids[i];
    int index = id != 0 ? state_.find(id) : -1;
    if (index < 0) {
      // A new landmark (§6): initialize from the inverse observation and augment the covariance.
      if (!valid_observation(obs, m_model)) {
        ++report.rejected;
        continue;
      }
      const auto init = model_->initialize(state_.pose(), obs);
      if (!init) {
        ++report.rejected;
        continue;
      }
      if (id == 0) id = next_auto_id_++;
      index = state_.add_landmark(id, model_->landmark_kind(), *init, obs.R);
      if (index < 0) {
        ++report.rejected;
        continue;
      }
      LandmarkSlot& s = state_.slot(index);
      s.observations = 1;
      s.last_update_time = time_;
      ++report.new_landmarks;
      report.associated_ids[i] = id;
      continue;
    }
    Linearization lin;
    if (!linearize(index, obs, true, lin)) {
      ++report.rejected;
      continue;
    }
    if (known[i] && opt_.gate_known_ids && lin.mahalanobis2 >= gate_[static_cast<std::size_t>(lin.e.size())]) {
      ++report.rejected;
      continue;
    }
    if (!correct(obs, lin, report)) {
      ++report.rejected;
      continue;
    }
    LandmarkSlot& s = state_.slot(index);
    ++s.observations;
    s.last_update_time = time_;
    ++report.updates;
    report.nis_sum += lin.mahalanobis2;
    report.associated_ids[i] = id;
  }
  return report;
}

void CovarianceSlamFilter::add_to_mean(const Eigen::VectorXd& dX) {
  auto X = state_.X();
  X += dX;
  X(2) = core::wrap_angle(X(2));
}

void CovarianceSlamFilter::add_to_mean_local(const Linearization& lin, const VecX6& dX_r, const VecX6& dX_m) {
  const auto& s = state_.slot(lin.index);
  auto X = state_.X();
  X.head(3) += dX_r;
  X.segment(s.offset, s.dim) += dX_m;
  X(2) = core::wrap_angle(X(2));
}

void CovarianceSlamFilter::joseph_update_dense(const Eigen::MatrixXd& K, const Linearization& lin) {
  // (I−KH)P(I−KH)ᵀ + KRKᵀ = P − K(PHᵀ)ᵀ − (PHᵀ)Kᵀ + K S Kᵀ = P − K Wᵀ − W Kᵀ, W = PHᵀ − ½ K S.
  const Eigen::Index n = K.rows(), m = K.cols();
  // One pass over P (the update is memory-bound): P −= [K W] [W K]ᵀ.
  Eigen::MatrixXd A(n, 2 * m), B(n, 2 * m);
  A.leftCols(m) = K;
  A.rightCols(m) = lin.PHt;
  A.rightCols(m).noalias() -= 0.5 * K * lin.S;
  B.leftCols(m) = A.rightCols(m);
  B.rightCols(m) = K;
  auto P = state_.P();
  P.noalias() -= A * B.transpose();
}

void CovarianceSlamFilter::joseph_update_local(const MatX6& K_r, const MatX6& K_m, const Linearization& lin) {
  const auto& s = state_.slot(lin.index);
  const int off = s.offset, d = s.dim;
  Eigen::MatrixXd W = lin.PHt;
  W.topRows(3).noalias() -= 0.5 * K_r * lin.S;
  W.middleRows(off, d).noalias() -= 0.5 * K_m * lin.S;
  auto P = state_.P();
  // K Wᵀ has non-zero rows only on the pose and landmark j; W Kᵀ only the matching columns.
  P.topRows(3).noalias() -= K_r * W.transpose();
  P.middleRows(off, d).noalias() -= K_m * W.transpose();
  P.leftCols(3).noalias() -= W * K_r.transpose();
  P.middleCols(off, d).noalias() -= W * K_m.transpose();
}

VecX6 CovarianceSlamFilter::posterior_error(const Observation& obs, int index) const {
  const LandmarkSlot& s = state_.slot(index);
  const MeasurementModel* mdl = model_for(s.kind);
  if (!mdl) return {};
  const auto z_hat = mdl->predict(state_.pose(), state_.landmark_mean(index), nullptr, nullptr);
  if (!z_hat) return {};
  return mdl->residual(obs.z, *z_hat);
}

VecX6 CovarianceSlamFilter::memory_error(int index, int m, double reacquire_after_s) const {
  const LandmarkSlot& s = state_.slot(index);
  if (s.posterior_error.size() != m || time_ - s.last_update_time > reacquire_after_s) return VecX6::Zero(m);
  return s.posterior_error;
}

bool CovarianceSlamFilter::add_landmark_noise(std::uint64_t id, const MatX6& Q) {
  const int index = state_.find(id);
  if (index < 0) return false;
  const auto& s = state_.slot(index);
  if (Q.rows() != s.dim || Q.cols() != s.dim || !Q.allFinite()) return false;
  state_.P().block(s.offset, s.offset, s.dim, s.dim) += 0.5 * (Q + Q.transpose());
  return true;
}

std::vector<std::uint64_t> CovarianceSlamFilter::landmark_ids() const {
  std::vector<std::uint64_t> ids;
  ids.reserve(state_.num_landmarks());
  for (const auto& s : state_.slots()) ids.push_back(s.id);
  return ids;
}

std::optional<LandmarkEstimate> CovarianceSlamFilter::landmark(std::uint64_t id) const {
  const int index = state_.find(id);
  if (index < 0) return std::nullopt;
  const auto& s = state_.slot(index);
  LandmarkEstimate e;
  e.id = s.id;
  e.kind = s.kind;
  e.mean = state_.landmark_mean(index);
  e.covariance = state_.landmark_covariance(index);
  e.observations = s.observations;
  e.active = s.active;
  return e;
}

std::vector<LandmarkEstimate> CovarianceSlamFilter::landmarks() const {
  std::vector<LandmarkEstimate> out;
  out.reserve(state_.num_landmarks());
  for (const auto& s : state_.slots()) out.push_back(*landmark(s.id));
  return out;
}

bool CovarianceSlamFilter::reparameterize_landmark(std::uint64_t id, LandmarkKind kind, const VecX6& mean, const MatX6& J) {
  if (!model_for(kind)) return false;
  return state_.reparameterize(id, kind, mean, J);
}

FilterSnapshot CovarianceSlamFilter::snapshot() const {
  FilterSnapshot snap;
  snap.filter = kind();
  snap.mean = state_.X();
  snap.dense = state_.P();
  snap.extra = {2.0, time_, static_cast<double>(next_auto_id_ - opt_.auto_id_base)};
  for (const auto& s : state_.slots()) {
    FilterSnapshot::Slot slot;
    slot.id = s.id;
    slot.kind = s.kind;
    slot.observations = s.observations;
    slot.posterior_error = s.posterior_error;
    slot.active = s.active;
    snap.landmarks.push_back(std::move(slot));
    snap.extra.push_back(s.last_update_time);
  }
  snap.extra.insert(snap.extra.end(), {propagated_pose_.x, propagated_pose_.y, propagated_pose_.theta});
  for (const auto& s : state_.slots()) {
    for (int k = 0; k < s.dim; ++k) snap.extra.push_back(k < s.first_estimate.size() ? s.first_estimate(k) : snap.mean(s.offset + k));
  }
  return snap;
}

void CovarianceSlamFilter::restore(const FilterSnapshot& snap) {
  if (snap.filter != kind()) throw std::invalid_argument("restore: snapshot of '" + snap.filter + "' into a '" + kind() + "' filter");
  const std::size_t n_slots = snap.landmarks.size();
  const std::size_t n_lm = snap.mean.size() >= 3 ? static_cast<std::size_t>(snap.mean.size()) - 3 : 0;
  const bool v1 = snap.extra.size() == 3 + n_slots && !snap.extra.empty() && snap.extra[0] == 1.0;
  const bool v2 = snap.extra.size() == 6 + n_slots + n_lm && snap.extra[0] == 2.0;
  if (!v1 && !v2) throw std::invalid_argument("restore: unexpected 'extra' block (format or landmark count)");
  std::size_t fe = 6 + n_slots;  // v2: the first first-estimate coordinate
  std::vector<LandmarkSlot> slots;
  int off = 3;
  for (std::size_t k = 0; k < snap.landmarks.size(); ++k) {
    const auto& in = snap.landmarks[k];
    LandmarkSlot s;
    s.id = in.id;
    s.kind = in.kind;
    s.dim = landmark_dim(in.kind);
    s.offset = off;
    s.observations = in.observations;
    s.posterior_error = in.posterior_error;
    s.active = in.active;
    s.last_update_time = snap.extra[3 + k];
    if (v2 && off + s.dim <= snap.mean.size()) {
      s.first_estimate = Eigen::Map<const Eigen::VectorXd>(snap.extra.data() + fe, s.dim);
      fe += static_cast<std::size_t>(s.dim);
    } else if (off + s.dim <= snap.mean.size()) {
      s.first_estimate = snap.mean.segment(off, s.dim);
    }
    off += s.dim;
    slots.push_back(std::move(s));
  }
  CovarianceSlamState st;
  if (!st.assign(snap.mean, snap.dense, std::move(slots))) throw std::invalid_argument("restore: inconsistent state sizes");
  state_ = std::move(st);
  propagated_pose_ = v2 ? core::Pose2(snap.extra[3 + n_slots], snap.extra[4 + n_slots], snap.extra[5 + n_slots]) : state_.pose();
  time_ = snap.extra[1];
  next_auto_id_ = opt_.auto_id_base + static_cast<std::uint64_t>(snap.extra[2]);
}

}  // namespace dvslam::estimation
