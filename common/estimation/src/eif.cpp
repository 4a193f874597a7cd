#include "dvslam/estimation/eif.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "dvslam/estimation/chi2.hpp"
#include "dvslam/estimation/data_association.hpp"
#include "information_common.hpp"

namespace dvslam::estimation {

Eif::Eif(std::shared_ptr<const MeasurementModel> model, FilterOptions common, EifOptions options)
    : common_(std::move(common)),
      opt_(options),
      model_(std::move(model)),
      motion_(common_.motion),
      d_(0),
      gate_(0.0),
      next_auto_id_(common_.auto_id_base) {
  if (!model_) throw std::invalid_argument("Eif: null measurement model");
  validate_filter_options(common_, "eif");
  d_ = model_->landmark_dim();
  gate_ = chi2_quantile(common_.association_gate_probability, model_->z_dim());
  initialize(core::Pose2{}, Eigen::Matrix3d::Identity() * 1e-6);
}

void Eif::initialize(const core::Pose2& r0, const Eigen::Matrix3d& P0) {
  Eigen::Matrix3d Om;
  if (!detail::invert_spd(Eigen::Matrix3d(0.5 * (P0 + P0.transpose())), Om))
    throw std::invalid_argument("Eif::initialize: P0 is not symmetric positive definite");
  Omega_ = Om;
  mu_ = r0.vector();
  mu_(2) = core::wrap_angle(mu_(2));
  xi_ = Omega_ * mu_;
  slots_.clear();
  index_.clear();
  next_auto_id_ = common_.auto_id_base;
  changed();
}

void Eif::predict(const Control& u) {
  if (!(u.dt > 0.0) || !std::isfinite(u.v) || !std::isfinite(u.w) || !std::isfinite(u.vy) || !(u.var_vy >= 0.0) || !u.M.allFinite()) return;
  Eigen::Matrix3d F_r;
  Eigen::Matrix<double, 3, 2> F_u;
  const core::Pose2 r1 = motion_.predict(pose(), u, &F_r, &F_u);
  const Eigen::Matrix3d Q = motion_.process_noise(F_u, u, pose().theta);
  // §5.4 (PR table 12.2) in dense form: Φ = (I+Ψ)ᵀ Ω (I+Ψ) with I + Ψ = blockdiag(F_r⁻¹, I), i.e. only the
  // pose rows and columns change; Ω̄ = Φ − Φ F_xᵀ W F_x Φ with W = (Q⁻¹ + F_x Φ F_xᵀ)⁻¹.
  const Eigen::Matrix3d A = F_r.inverse();
  Omega_.topRows(3) = (A.transpose() * Omega_.topRows(3)).eval();
  Omega_.leftCols(3) = (Omega_.leftCols(3) * A).eval();
  const Eigen::Matrix3d W = detail::motion_gain(Q, Omega_.topLeftCorner<3, 3>());
  const Eigen::MatrixXd Phi_c = Omega_.leftCols(3);
  Omega_.noalias() -= Phi_c * W * Phi_c.transpose();
  Omega_ = (0.5 * (Omega_ + Omega_.transpose())).eval();
  // μ is exact in the EIF, so ξ̄ = Ω̄ μ̄ with μ̄ = μ + F_xᵀ δ (θ wrapped).
  mu_.head<3>() = r1.vector();
  xi_.noalias() = Omega_ * mu_;
  changed();
}

const Eigen::LLT<Eigen::MatrixXd>& Eif::factor() const {
  if (!llt_valid_) {
    llt_.compute(Omega_);
    llt_valid_ = true;
  }
  return llt_;
}

bool Eif::recover_mean() {
  const auto& llt = factor();
  if (llt.info() != Eigen::Success) return false;
  Eigen::VectorXd mu = llt.solve(xi_);
  if (!mu.allFinite()) return false;
  mu_ = std::move(mu);
  wrap_heading();
  P_valid_ = false;
  return true;
}

void Eif::wrap_heading() {
  const double w = core::wrap_angle(mu_(2));
  if (w != mu_(2)) {
    xi_ += Omega_.col(2) * (w - mu_(2));
    mu_(2) = w;
  }
}

core::Pose2 Eif::pose() const { return {mu_(0), mu_(1), mu_(2)}; }

const Eigen::MatrixXd& Eif::covariance() const {
  if (!P_valid_) {
    P_cache_ = factor().solve(Eigen::MatrixXd::Identity(Omega_.rows(), Omega_.cols()));
    P_cache_ = (0.5 * (P_cache_ + P_cache_.transpose())).eval();
    P_valid_ = true;
  }
  return P_cache_;
}

Eigen::Matrix3d Eif::pose_covariance() const {
  if (P_valid_) return P_cache_.topLeftCorner<3, 3>();
  Eigen::MatrixXd E = Eigen::MatrixXd::Zero(Omega_.rows(), 3);
  E.topRows(3).setIdentity();
  const Eigen::Matrix3d P = Eigen::MatrixXd(factor().solve(E)).topRows(3);
  return 0.5 * (P + P.transpose());
}

Eigen::MatrixXd Eif::joint_covariance(std::size_t i) const {
  const Eigen::MatrixXd& P = covariance();
  const long o = offset(i);
  Eigen::MatrixXd J(3 + d_, 3 + d_);
  J.topLeftCorner(3, 3) = P.topLeftCorner(3, 3);
  J.topRightCorner(3, d_) = P.block(0, o, 3, d_);
  J.bottomLeftCorner(d_, 3) = P.block(o, 0, d_, 3);
  J.bottomRightCorner(d_, d_) = P.block(o, o, d_, d_);
  return J;
}

std::vector<std::uint64_t> Eif::landmark_ids() const {
  std::vector<std::uint64_t> ids;
  ids.reserve(slots_.size());
  for (const auto& s : slots_) ids.push_back(s.id);
  return ids;
}

std::optional<LandmarkEstimate> Eif::landmark(std::uint64_t id) const {
  const auto it = index_.find(id);
  if (it == index_.end()) return std::nullopt;
  const std::size_t i = it->second;
  const Eigen::MatrixXd J = joint_covariance(i);
  LandmarkEstimate e;
  e.id = id;
  e.kind = model_->landmark_kind();
  e.mean = mu_.segment(offset(i), d_);
  e.covariance = J.bottomRightCorner(d_, d_);
  e.observations = slots_[i].observations;
  e.active = true;
  return e;
}

std::vector<LandmarkEstimate> Eif::landmarks() const {
  std::vector<LandmarkEstimate> out;
  if (slots_.empty()) return out;
  const Eigen::MatrixXd P = covariance();
  out.reserve(slots_.size());
  for (std::size_t i = 0; i < slots_.size(); ++i) {
    LandmarkEstimate e;
    e.id = slots_[i].id;
    e.kind = model_->landmark_kind();
    e.mean = mu_.segment(offset(i), d_);
    e.covariance = P.block(offset(i), offset(i), d_, d_);
    e.observations = slots_[i].observations;
    e.active = true;
    out.push_back(std::move(e));
  }
  return out;
}

std::optional<Innovation> Eif::innovation_at(const Observation& obs, std::size_t i, MatX3* H_r_out, MatX6* H_m_out,
                                             bool via_factor) const {
  if (!detail::observation_ok(obs, model_->z_dim())) return std::nullopt;
  MatX3 H_r;
  MatX6 H_m;
  const VecX6 m = mu_.segment(offset(i), d_);
  const auto z_hat = model_->predict(pose(), m, &H_r, &H_m);
  if (!z_hat) return std::nullopt;
  Innovation inn;
  inn.e = model_->residual(obs.z, *z_hat);
  if (via_factor && !P_valid_) {
    // H P Hᵀ = Yᵀ Y with Y = L⁻¹ Hᵀ (Ω = L Lᵀ).
    const long n = Omega_.rows();
    Eigen::MatrixXd Ht = Eigen::MatrixXd::Zero(n, model_->z_dim());
    Ht.topRows(3) = H_r.transpose();
    Ht.middleRows(offset(i), d_) = H_m.transpose();
    const Eigen::MatrixXd Y = factor().matrixL().solve(Ht);
    inn.S = Y.transpose() * Y + obs.R;
  } else {
    const Eigen::MatrixXd J = joint_covariance(i);
    Eigen::MatrixXd H(model_->z_dim(), 3 + d_);
    H << H_r, H_m;
    inn.S = H * J * H.transpose() + obs.R;
  }
  inn.S = (0.5 * (inn.S + inn.S.transpose())).eval();
  Eigen::LDLT<MatX6> ldlt(inn.S);
  if (ldlt.info() != Eigen::Success || !(ldlt.vectorD().array() > 0).all()) return std::nullopt;
  inn.mahalanobis2 = inn.e.dot(ldlt.solve(inn.e));
  if (H_r_out) *H_r_out = H_r;
  if (H_m_out) *H_m_out = H_m;
  return inn;
}

std::optional<Innovation> Eif::innovation(const Observation& obs, std::uint64_t id) const {
  const auto it = index_.find(id);
  if (it == index_.end()) return std::nullopt;
  return innovation_at(obs, it->second, nullptr, nullptr, false);
}

bool Eif::add_landmark_noise(std::uint64_t id, const MatX6& Qin) {
  const auto it = index_.find(id);
  if (it == index_.end() || Qin.rows() != d_ || Qin.cols() != d_ || !Qin.allFinite()) return false;
  const long o = offset(it->second);
  const Eigen::MatrixXd Q = 0.5 * (Qin + Qin.transpose());
  const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(d_, d_);
  const Eigen::MatrixXd G = (I + Q * Omega_.block(o, o, d_, d_)).partialPivLu().inverse();
  if (!G.allFinite()) return false;
  Eigen::MatrixXd F = G * Q;
  F = (0.5 * (F + F.transpose())).eval();
  const Eigen::MatrixXd C = Omega_.middleCols(o, d_);
  const Eigen::VectorXd Fxi = F * xi_.segment(o, d_);
  Omega_.noalias() -= C * F * C.transpose();
  Omega_ = (0.5 * (Omega_ + Omega_.transpose())).eval();
  xi_.noalias() -= C * Fxi;
  changed();
  return true;
}

bool Eif::update_landmark(const Observation& obs, std::size_t i, const MatX3& H_r, const MatX6& H_m, const VecX6& e) {
  MatX6 Rinv;
  if (!detail::invert_spd(obs.R, Rinv)) return false;
  const long o = offset(i);
  // §5.4 measurement update: Ω += Hᵀ R⁻¹ H; ξ += Hᵀ R⁻¹ (z − h(μ̄) + H μ̄) (note the + H μ̄).
  const VecX6 v = e + H_r * mu_.head<3>() + H_m * mu_.segment(o, d_);
  const MatX6 Rinv_Hm = Rinv * H_m;
  const Eigen::MatrixXd Rinv_Hr = Rinv * H_r;
  Omega_.topLeftCorner(3, 3) += H_r.transpose() * Rinv_Hr;
  const Eigen::MatrixXd Orm = H_r.transpose() * Rinv_Hm;
  Omega_.block(0, o, 3, d_) += Orm;
  Omega_.block(o, 0, d_, 3) += Orm.transpose();
  Omega_.block(o, o, d_, d_) += H_m.transpose() * Rinv_Hm;
  xi_.head<3>() += H_r.transpose() * (Rinv * v);
  xi_.segment(o, d_) += H_m.transpose() * (Rinv * v);
  P_valid_ = false;
  if (llt_valid_ && llt_.info() == Eigen::Success) {
    // Keep the factor of Ω: Hᵀ R⁻¹ H = Σ_k (Hᵀ u_k)(Hᵀ u_k)ᵀ with R⁻¹ = U Uᵀ, z_dim rank-one updates.
    Eigen::LLT<MatX6> lr(Rinv);
    if (lr.info() == Eigen::Success) {
      const MatX6 U = lr.matrixL();
      Eigen::VectorXd w = Eigen::VectorXd::Zero(Omega_.rows());
      for (long k = 0; k < U.cols(); ++k) {
        w.head<3>() = H_r.transpose() * U.col(k);
        w.segment(o, d_) = H_m.transpose() * U.col(k);
        llt_.rankUpdate(w, 1.0);
      }
      if (llt_.info() != Eigen::Success) llt_valid_ = false;
    } else {
      llt_valid_ = false;
    }
  } else {
    llt_valid_ = false;
  }
  return recover_mean();
}

bool Eif::add_landmark(const Observation& obs, std::uint64_t id) {
  const auto init = model_->initialize(pose(), obs);
  if (!init || init->m.size() != d_) return false;
  // Augmentation in information form: m = g(r, z) linearized as m ≈ G_r r + c + G_z w, w ~ N(0, R), plus
  // the prior P_extra of unobserved directions: N = G_z R G_zᵀ + P_extra, c = m₀ − G_r μ_r. The joint
  // information is Ω_rr += G_rᵀ N⁻¹ G_r, Ω_rm = −G_rᵀ N⁻¹, Ω_mm = N⁻¹; ξ_r −= G_rᵀ N⁻¹ c, ξ_m = N⁻¹ c
  // (the information form of the covariance augmentation of §3.1; μ stays exact).
  MatX6 Ninv;
  if (!detail::augmentation_information(*init, obs.R, Ninv)) return false;
  const VecX6 c = init->m - init->G_r * mu_.head<3>();
  const long n = Omega_.rows();
  Omega_.conservativeResize(n + d_, n + d_);
  Omega_.rightCols(d_).setZero();
  Omega_.bottomRows(d_).setZero();
  xi_.conservativeResize(n + d_);
  mu_.conservativeResize(n + d_);
  const Eigen::MatrixXd GtN = init->G_r.transpose() * Ninv;  // 3×d
  Omega_.topLeftCorner(3, 3) += GtN * init->G_r;
  Omega_.block(0, n, 3, d_) = -GtN;
  Omega_.block(n, 0, d_, 3) = -GtN.transpose();
  Omega_.block(n, n, d_, d_) = Ninv;
  xi_.head<3>() -= GtN * c;
  xi_.segment(n, d_) = Ninv * c;
  mu_.segment(n, d_) = init->m;
  changed();
  index_[id] = slots_.size();
  slots_.push_back(Slot{id, 1});
  return true;
}

UpdateReport Eif::update(const std::vector<Observation>& observations) {
  UpdateReport rep;
  rep.associated_ids.assign(observations.size(), 0);
  const int zd = model_->z_dim();
  // Id-less observations: Mahalanobis nearest neighbour with a χ² gate (§5.1) against the map before
  // this frame's updates, one-to-one (the same association as the covariance filters).
  std::vector<std::uint64_t> ids(observations.size(), 0);
  std::vector<Observation> unknown;
  std::vector<std::size_t> unknown_index;
  for (std::size_t k = 0; k < observations.size(); ++k) {
    ids[k] = observations[k].landmark_id;
    if (ids[k] == 0 && detail::observation_ok(observations[k], zd)) {
      unknown.push_back(observations[k]);
      unknown_index.push_back(k);
    }
  }
  if (!unknown.empty() && !slots_.empty()) {
    const auto assoc = associate_nearest_neighbour(*this, unknown, common_.association_gate_probability);
    for (std::size_t u = 0; u < assoc.size(); ++u) ids[unknown_index[u]] = assoc[u].landmark_id;
  }
  for (std::size_t k = 0; k < observations.size(); ++k) {
    const Observation& obs = observations[k];
    if (!detail::observation_ok(obs, zd)) {
      ++rep.rejected;
      continue;
    }
    std::uint64_t id = ids[k];
    const auto it = id != 0 ? index_.find(id) : index_.end();
    if (it == index_.end()) {
      // A new landmark (§6).
      if (id == 0) id = next_auto_id_;
      if (!add_landmark(obs, id)) {
        ++rep.rejected;
        continue;
      }
      if (ids[k] == 0) ++next_auto_id_;
      ++rep.new_landmarks;
      rep.associated_ids[k] = id;
      continue;
    }
    const std::size_t i = it->second;
    MatX3 H_r;
    MatX6 H_m;
    const auto inn = innovation_at(obs, i, &H_r, &H_m, true);
    if (!inn || (obs.landmark_id != 0 && common_.gate_known_ids && inn->mahalanobis2 >= gate_)) {
      ++rep.rejected;
      continue;
    }
    if (!update_landmark(obs, i, H_r, H_m, inn->e)) {
      ++rep.rejected;
      continue;
    }
    ++slots_[i].observations;
    ++rep.updates;
    rep.nis_sum += inn->mahalanobis2;
    rep.associated_ids[k] = id;
  }
  return rep;
}

FilterSnapshot Eif::snapshot() const {
  FilterSnapshot s;
  s.filter = "eif";
  s.mean = mu_;
  s.dense = Omega_;
  s.xi = xi_;
  s.landmarks.reserve(slots_.size());
  for (const auto& sl : slots_) {
    FilterSnapshot::Slot o;
    o.id = sl.id;
    o.kind = model_->landmark_kind();
    o.observations = sl.observations;
    o.active = true;
    s.landmarks.push_back(o);
  }
  s.extra = {static_cast<double>(next_auto_id_ - common_.auto_id_base)};
  return s;
}

void Eif::restore(const FilterSnapshot& s) {
  const long n = 3 + static_cast<long>(s.landmarks.size()) * d_;
  if (s.filter != "eif") throw std::invalid_argument("Eif::restore: snapshot of filter '" + s.filter + "'");
  if (s.mean.size() != n || s.xi.size() != n || s.dense.rows() != n || s.dense.cols() != n)
    throw std::invalid_argument("Eif::restore: dimensions do not match " + std::to_string(s.landmarks.size()) +
                                " landmarks of dimension " + std::to_string(d_));
  std::unordered_map<std::uint64_t, std::size_t> index;
  std::vector<Slot> slots;
  for (const auto& sl : s.landmarks) {
    if (sl.kind != model_->landmark_kind())
      throw std::invalid_argument("Eif::restore: landmark kind does not match the measurement model");
    if (sl.id == 0 || !index.emplace(sl.id, slots.size()).second)
      throw std::invalid_argument("Eif::restore: zero or duplicate landmark id " + std::to_string(sl.id));
    slots.push_back(Slot{sl.id, sl.observations});
  }
  if (!s.mean.allFinite() || !s.xi.allFinite() || !s.dense.allFinite())
    throw std::invalid_argument("Eif::restore: non-finite values");
  Omega_ = s.dense;
  xi_ = s.xi;
  mu_ = s.mean;
  slots_ = std::move(slots);
  index_ = std::move(index);
  next_auto_id_ = common_.auto_id_base;
  if (!s.extra.empty() && s.extra[0] >= 0) next_auto_id_ += static_cast<std::uint64_t>(s.extra[0]);
  for (const auto& sl : slots_)
    if (sl.id >= common_.auto_id_base) next_auto_id_ = std::max(next_auto_id_, sl.id + 1);
  changed();
}

}  // namespace dvslam::estimation
