#include "dvslam/estimation/slam_state.hpp"

#include <unordered_set>

#include <algorithm>

namespace dvslam::estimation {

int CovarianceSlamState::capacity_for(int n) {
  // Geometric growth by 1.5 from 32, rounded up to a multiple of 8 (columns stay 64-byte aligned
  // relative to the buffer). Depends on n only, so restore() reproduces the layout.
  int c = 32;
  while (c < n) c = ((c + c / 2) + 7) / 8 * 8;
  return c;
}

void CovarianceSlamState::resize_storage(int n) {
  const int c = capacity_for(n);
  if (c == capacity()) return;
  const int keep = std::min(n_, n);
  Eigen::MatrixXd P_new = Eigen::MatrixXd::Zero(c, c);
  Eigen::VectorXd X_new = Eigen::VectorXd::Zero(c);
  P_new.topLeftCorner(keep, keep) = P_buf_.topLeftCorner(keep, keep);
  X_new.head(keep) = X_buf_.head(keep);
  P_buf_.swap(P_new);
  X_buf_.swap(X_new);
}

void CovarianceSlamState::reset(const core::Pose2& r0, const Eigen::Matrix3d& P0) {
  slots_.clear();
  index_.clear();
  n_ = 3;
  const int c = capacity_for(3);
  P_buf_ = Eigen::MatrixXd::Zero(c, c);
  X_buf_ = Eigen::VectorXd::Zero(c);
  set_pose(r0);
  P_buf_.topLeftCorner<3, 3>() = 0.5 * (P0 + P0.transpose());
}

void CovarianceSlamState::set_pose(const core::Pose2& r) {
  X_buf_(0) = r.x;
  X_buf_(1) = r.y;
  X_buf_(2) = core::wrap_angle(r.theta);
}

void CovarianceSlamState::apply_motion(const core::Pose2& r_new, const Eigen::Matrix3d& F_r, const Eigen::Matrix3d& Q) {
  set_pose(r_new);
  Eigen::Matrix3d P_rr = F_r * P_buf_.topLeftCorner<3, 3>() * F_r.transpose() + Q;
  P_buf_.topLeftCorner<3, 3>() = 0.5 * (P_rr + P_rr.transpose());
  const int nm = n_ - 3;
  if (nm > 0) {
    // P_r,m ← F_r P_r,m and its transpose: only the pose rows/columns change (O(n)).
    Eigen::Matrix<double, 3, Eigen::Dynamic> P_rm = F_r * P_buf_.block(0, 3, 3, nm);
    P_buf_.block(0, 3, 3, nm) = P_rm;
    P_buf_.block(3, 0, nm, 3) = P_rm.transpose();
  }
}

int CovarianceSlamState::find(std::uint64_t id) const {
  const auto it = index_.find(id);
  return it == index_.end() ? -1 : it->second;
}

VecX6 CovarianceSlamState::landmark_mean(int index) const {
  const auto& s = slot(index);
  return X_buf_.segment(s.offset, s.dim);
}

MatX6 CovarianceSlamState::landmark_covariance(int index) const {
  const auto& s = slot(index);
  return P_buf_.block(s.offset, s.offset, s.dim, s.dim);
}

int CovarianceSlamState::add_landmark(std::uint64_t id, LandmarkKind kind, const LandmarkInit& init, const MatX6& R) {
  const int d = landmark_dim(kind);
  if (find(id) >= 0 || init.m.size() != d || init.G_r.rows() != d || init.G_z.rows() != d ||
      init.G_z.cols() != R.rows() || R.rows() != R.cols() || !init.m.allFinite()) {
    return -1;
  }
  const int off = n_;
  resize_storage(n_ + d);
  const Eigen::Matrix3d P_rr = P_buf_.topLeftCorner<3, 3>();
  // P_m,· = G_r P_r,· over the existing state (§3.1).
  Eigen::MatrixXd P_mx = init.G_r * P_buf_.topRows(3).leftCols(n_);
  MatX6 P_mm = init.G_r * P_rr * init.G_r.transpose() + init.G_z * R * init.G_z.transpose();
  if (init.P_extra.size() == d * d) P_mm += init.P_extra;
  P_mm = 0.5 * (P_mm + P_mm.transpose()).eval();
  P_buf_.block(off, 0, d, n_) = P_mx;
  P_buf_.block(0, off, n_, d) = P_mx.transpose();
  P_buf_.block(off, off, d, d) = P_mm;
  X_buf_.segment(off, d) = init.m;
  n_ += d;
  LandmarkSlot s;
  s.id = id;
  s.kind = kind;
  s.offset = off;
  s.dim = d;
  s.first_estimate = init.m;
  slots_.push_back(std::move(s));
  index_[id] = static_cast<int>(slots_.size()) - 1;
  return static_cast<int>(slots_.size()) - 1;
}

bool CovarianceSlamState::reparameterize(std::uint64_t id, LandmarkKind new_kind, const VecX6& new_mean, const MatX6& J) {
  const int idx = find(id);
  if (idx < 0) return false;
  LandmarkSlot& s = slots_[static_cast<std::size_t>(idx)];
  const int d_old = s.dim, d_new = landmark_dim(new_kind);
  if (new_mean.size() != d_new || J.rows() != d_new || J.cols() != d_old || !new_mean.allFinite() || !J.allFinite())
    return false;
  const int off = s.offset, n_old = n_, n_new = n_ - d_old + d_new;
  // Cross-covariances with everything else: J P_m,· (rows of the landmark, columns outside it).
  const int before = off, after = n_old - off - d_old;
  Eigen::MatrixXd C_before = J * P_buf_.block(off, 0, d_old, before);
  Eigen::MatrixXd C_after = J * P_buf_.block(off, off + d_old, d_old, after);
  MatX6 P_mm = J * P_buf_.block(off, off, d_old, d_old) * J.transpose();
  P_mm = 0.5 * (P_mm + P_mm.transpose()).eval();
  // Move the trailing blocks when the dimension changes.
  Eigen::MatrixXd P_tail = P_buf_.block(off + d_old, off + d_old, after, after);
  Eigen::MatrixXd P_tail_before = P_buf_.block(off + d_old, 0, after, before);
  Eigen::VectorXd X_tail = X_buf_.segment(off + d_old, after);
  if (n_new > n_old) resize_storage(n_new);
  P_buf_.block(off + d_new, off + d_new, after, after) = P_tail;
  P_buf_.block(off + d_new, 0, after, before) = P_tail_before;
  P_buf_.block(0, off + d_new, before, after) = P_tail_before.transpose();
  P_buf_.block(off, 0, d_new, before) = C_before;
  P_buf_.block(0, off, before, d_new) = C_before.transpose();
  P_buf_.block(off, off + d_new, d_new, after) = C_after;
  P_buf_.block(off + d_new, off, after, d_new) = C_after.transpose();
  P_buf_.block(off, off, d_new, d_new) = P_mm;
  X_buf_.segment(off + d_new, after) = X_tail;
  X_buf_.segment(off, d_new) = new_mean;
  if (n_new < n_old) {
    n_ = n_new;
    // Shrinking: rebuild the buffer at the capacity for the new size (deterministic layout).
    const int c = capacity_for(n_new);
    if (c != capacity()) {
      Eigen::MatrixXd P_new = Eigen::MatrixXd::Zero(c, c);
      Eigen::VectorXd X_new = Eigen::VectorXd::Zero(c);
      P_new.topLeftCorner(n_new, n_new) = P_buf_.topLeftCorner(n_new, n_new);
      X_new.head(n_new) = X_buf_.head(n_new);
      P_buf_.swap(P_new);
      X_buf_.swap(X_new);
    } else {
      // Keep the unused part of the buffer zero, as a fresh buffer would be.
      P_buf_.rightCols(c - n_new).setZero();
      P_buf_.bottomRows(c - n_new).setZero();
      X_buf_.tail(c - n_new).setZero();
    }
  }
  n_ = n_new;
  s.kind = new_kind;
  s.dim = d_new;
  s.posterior_error.resize(0);
  s.first_estimate = new_mean;
  for (std::size_t k = static_cast<std::size_t>(idx) + 1; k < slots_.size(); ++k) slots_[k].offset += d_new - d_old;
  return true;
}

void CovarianceSlamState::symmetrize() {
  auto P_ = P();
  for (int j = 0; j < n_; ++j) {
    for (int i = j + 1; i < n_; ++i) {
      const double v = 0.5 * (P_(i, j) + P_(j, i));
      P_(i, j) = v;
      P_(j, i) = v;
    }
  }
}

bool CovarianceSlamState::assign(const Eigen::VectorXd& X, const Eigen::MatrixXd& P, std::vector<LandmarkSlot> slots) {
  const int n = static_cast<int>(X.size());
  if (n < 3 || P.rows() != n || P.cols() != n) return false;
  int off = 3;
  for (auto& s : slots) {
    if (s.dim != landmark_dim(s.kind) || s.offset != off) return false;
    off += s.dim;
  }
  if (off != n) return false;
  const int c = capacity_for(n);
  P_buf_ = Eigen::MatrixXd::Zero(c, c);
  X_buf_ = Eigen::VectorXd::Zero(c);
  P_buf_.topLeftCorner(n, n) = P;
  X_buf_.head(n) = X;
  n_ = n;
  slots_ = std::move(slots);
  rebuild_index();
  return index_.size() == slots_.size();
}

std::size_t CovarianceSlamState::remove_landmarks(const std::vector<std::uint64_t>& ids) {
  std::unordered_set<std::uint64_t> gone;
  for (auto id : ids)
    if (find(id) >= 0) gone.insert(id);
  if (gone.empty()) return 0;
  std::vector<int> keep = {0, 1, 2};
  std::vector<LandmarkSlot> slots;
  int off = 3;
  for (const auto& sl : slots_) {
    if (gone.count(sl.id)) continue;
    for (int k = 0; k < sl.dim; ++k) keep.push_back(sl.offset + k);
    LandmarkSlot moved = sl;
    moved.offset = off;
    off += sl.dim;
    slots.push_back(std::move(moved));
  }
  const Eigen::VectorXd X = X_buf_.head(n_)(keep);
  const Eigen::MatrixXd P = P_buf_.topLeftCorner(n_, n_)(keep, keep);
  const int n = static_cast<int>(keep.size());
  n_ = n;
  resize_storage(n);
  X_buf_.head(n) = X;
  P_buf_.topLeftCorner(n, n) = P;
  slots_ = std::move(slots);
  rebuild_index();
  return gone.size();
}

int CovarianceSlamState::insert_landmark(std::uint64_t id, LandmarkKind kind, const VecX6& m, const MatX6& P_mm,
                                         std::uint32_t observations) {
  const int d = landmark_dim(kind);
  if (find(id) >= 0 || m.size() != d || P_mm.rows() != d || P_mm.cols() != d || !m.allFinite() || !P_mm.allFinite()) return -1;
  const int off = n_;
  resize_storage(n_ + d);
  P_buf_.block(off, 0, d, n_).setZero();
  P_buf_.block(0, off, n_, d).setZero();
  P_buf_.block(off, off, d, d) = 0.5 * (P_mm + P_mm.transpose());
  X_buf_.segment(off, d) = m;
  n_ += d;
  LandmarkSlot s;
  s.id = id;
  s.kind = kind;
  s.offset = off;
  s.dim = d;
  s.observations = observations;
  s.first_estimate = m;
  slots_.push_back(std::move(s));
  index_[id] = static_cast<int>(slots_.size()) - 1;
  return static_cast<int>(slots_.size()) - 1;
}

void CovarianceSlamState::rebuild_index() {
  index_.clear();
  for (std::size_t k = 0; k < slots_.size(); ++k) index_[slots_[k].id] = static_cast<int>(k);
}

}  // namespace dvslam::estimation
