#include "dvslam/estimation/block_sparse.hpp"

#include <algorithm>
#include <stdexcept>

namespace dvslam::estimation {

template <int D>
std::vector<Eigen::Triplet<double>> BlockSparseInformation<D>::triplets() const {
  std::vector<Eigen::Triplet<double>> t;
  t.reserve(9 + 2 * 3 * D * pose_nbr_.size() + rows_.size() * D * D + 2 * num_links() * D * D);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) t.emplace_back(r, c, pose_(r, c));
  for (std::size_t s = 0; s < pose_nbr_.size(); ++s) {
    const auto o = static_cast<int>(offset(pose_nbr_[s]));
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < D; ++c) t.emplace_back(r, o + c, pose_blocks_[s](r, c));
  }
  for (std::uint32_t i = 0; i < rows_.size(); ++i) {
    const Row& row = rows_[i];
    const auto oi = static_cast<int>(offset(i));
    if (row.pose_slot != kNone) {
      for (int r = 0; r < D; ++r)
        for (int c = 0; c < 3; ++c) t.emplace_back(oi + r, c, pose_blocks_[row.pose_slot](c, r));
    }
    for (int r = 0; r < D; ++r)
      for (int c = 0; c < D; ++c) t.emplace_back(oi + r, oi + c, row.diag(r, c));
    for (std::size_t k = 0; k < row.nbr.size(); ++k) {
      const auto oj = static_cast<int>(offset(row.nbr[k]));
      for (int r = 0; r < D; ++r)
        for (int c = 0; c < D; ++c) t.emplace_back(oi + r, oj + c, row.blocks[k](r, c));
    }
  }
  return t;
}

template <int D>
std::vector<std::uint32_t> BlockSparseInformation<D>::remove_landmarks(const std::vector<bool>& drop) {
  if (drop.size() != rows_.size()) throw std::logic_error("BlockSparseInformation::remove_landmarks: size mismatch");
  std::vector<std::uint32_t> new_index(rows_.size(), kNone);
  std::uint32_t n = 0;
  for (std::uint32_t i = 0; i < rows_.size(); ++i) {
    if (!drop[i]) {
      new_index[i] = n++;
    } else if (rows_[i].pose_slot != kNone) {
      throw std::logic_error("BlockSparseInformation::remove_landmarks: landmark linked to the pose");
    }
  }
  // The new position of every kept entry in its row (entries to dropped landmarks vanish; the order of
  // the others is kept), so that the mirrors can be translated without a search.
  std::vector<std::vector<std::uint32_t>> new_pos(rows_.size());
  for (std::uint32_t i = 0; i < rows_.size(); ++i) {
    if (drop[i]) continue;
    const Row& row = rows_[i];
    auto& np = new_pos[i];
    np.assign(row.nbr.size(), kNone);
    std::uint32_t m = 0;
    for (std::size_t k = 0; k < row.nbr.size(); ++k)
      if (!drop[row.nbr[k]]) np[k] = m++;
  }
  std::vector<Row> rows;
  rows.reserve(n);
  for (std::uint32_t i = 0; i < rows_.size(); ++i) {
    if (drop[i]) continue;
    Row& old = rows_[i];
    Row r;
    r.diag = old.diag;
    r.pose_slot = old.pose_slot;
    const std::size_t keep = static_cast<std::size_t>(
        std::count_if(old.nbr.begin(), old.nbr.end(), [&](std::uint32_t j) { return !drop[j]; }));
    r.nbr.reserve(keep);
    r.mirror.reserve(keep);
    r.blocks.reserve(keep);
    for (std::size_t k = 0; k < old.nbr.size(); ++k) {
      const std::uint32_t j = old.nbr[k];
      if (drop[j]) continue;
      r.nbr.push_back(new_index[j]);
      r.mirror.push_back(new_pos[j][old.mirror[k]]);
      r.blocks.push_back(old.blocks[k]);
    }
    rows.push_back(std::move(r));
  }
  rows_ = std::move(rows);
  for (auto& j : pose_nbr_) j = new_index[j];
  return new_index;
}

template <int D>
bool BlockSparseInformation<D>::from_triplets(std::size_t num_landmarks, const std::vector<Eigen::Triplet<double>>& t) {
  clear();
  rows_.resize(num_landmarks);
  for (auto& r : rows_) r.diag.setZero();
  const auto n = static_cast<long>(dim());
  // Block index of a state entry: -1 for the pose, else the landmark.
  auto block_of = [](long idx) { return idx < 3 ? -1L : (idx - 3) / D; };
  auto local_of = [](long idx) { return idx < 3 ? idx : (idx - 3) % D; };
  std::vector<std::uint32_t> lower_pose;  // landmarks with entries in the pose columns
  for (const auto& e : t) {
    const long r = e.row(), c = e.col();
    if (r < 0 || c < 0 || r >= n || c >= n) {
      clear();
      return false;
    }
    const long rb = block_of(r), cb = block_of(c);
    const long rl = local_of(r), cl = local_of(c);
    if (rb < 0 && cb < 0) {
      pose_(rl, cl) = e.value();
    } else if (rb < 0) {
      const std::uint32_t s = link_pose(static_cast<std::uint32_t>(cb));
      pose_blocks_[s](rl, cl) = e.value();
    } else if (cb < 0) {
      lower_pose.push_back(static_cast<std::uint32_t>(rb));
    } else if (rb == cb) {
      rows_[rb].diag(rl, cl) = e.value();
    } else {
      Row& row = rows_[rb];
      std::uint32_t k = find_position(static_cast<std::uint32_t>(rb), static_cast<std::uint32_t>(cb));
      if (k == kNone) {
        k = static_cast<std::uint32_t>(row.nbr.size());
        row.nbr.push_back(static_cast<std::uint32_t>(cb));
        row.mirror.push_back(kNone);
        row.blocks.push_back(MatD::Zero());
      }
      row.blocks[k](rl, cl) = e.value();
    }
  }
  // The structure must be symmetric: every link has its mirror, every pose column entry its pose row.
  for (std::uint32_t i = 0; i < rows_.size(); ++i) {
    Row& row = rows_[i];
    for (std::size_t k = 0; k < row.nbr.size(); ++k) {
      const std::uint32_t m = find_position(row.nbr[k], i);
      if (m == kNone) {
        clear();
        return false;
      }
      row.mirror[k] = m;
    }
  }
  for (std::uint32_t i : lower_pose) {
    if (!linked_to_pose(i)) {
      clear();
      return false;
    }
  }
  return true;
}

template <int D>
Eigen::SparseMatrix<double> BlockSparseInformation<D>::to_sparse() const {
  const auto t = triplets();
  const auto n = static_cast<Eigen::Index>(dim());
  Eigen::SparseMatrix<double> S(n, n);
  S.setFromTriplets(t.begin(), t.end());
  return S;
}

template <int D>
Eigen::SparseMatrix<double> BlockSparseInformation<D>::to_sparse_lower() const {
  const auto n = static_cast<Eigen::Index>(dim());
  // Column counts first, then fill each column with increasing row indices.
  std::vector<int> outer(static_cast<std::size_t>(n) + 1, 0);
  const auto np = pose_nbr_.size();
  for (int c = 0; c < 3; ++c) outer[c + 1] = (3 - c) + static_cast<int>(D * np);
  std::vector<std::vector<std::uint32_t>> lower_nbr(rows_.size());  // neighbours j > i, sorted
  for (std::uint32_t i = 0; i < rows_.size(); ++i) {
    for (std::uint32_t j : rows_[i].nbr)
      if (j > i) lower_nbr[i].push_back(j);
    std::sort(lower_nbr[i].begin(), lower_nbr[i].end());
    for (int c = 0; c < D; ++c) outer[offset(i) + c + 1] = (D - c) + static_cast<int>(D * lower_nbr[i].size());
  }
  for (Eigen::Index k = 0; k < n; ++k) outer[k + 1] += outer[k];
  std::vector<int> inner(static_cast<std::size_t>(outer[n]));
  std::vector<double> values(static_cast<std::size_t>(outer[n]));
  // Pose columns: the pose block's lower part, then the active landmarks in increasing order.
  std::vector<std::pair<std::uint32_t, std::uint32_t>> act;  // (landmark, slot)
  act.reserve(np);
  for (std::uint32_t s = 0; s < np; ++s) act.emplace_back(pose_nbr_[s], s);
  std::sort(act.begin(), act.end());
  for (int c = 0; c < 3; ++c) {
    int p = outer[c];
    for (int r = c; r < 3; ++r) {
      inner[p] = r;
      values[p++] = pose_(r, c);
    }
    for (const auto& [i, s] : act) {
      const auto o = static_cast<int>(offset(i));
      for (int r = 0; r < D; ++r) {
        inner[p] = o + r;
        values[p++] = pose_blocks_[s](c, r);
      }
    }
  }
  for (std::uint32_t i = 0; i < rows_.size(); ++i) {
    const Row& row = rows_[i];
    const auto oi = static_cast<int>(offset(i));
    for (int c = 0; c < D; ++c) {
      int p = outer[oi + c];
      for (int r = c; r < D; ++r) {
        inner[p] = oi + r;
        values[p++] = row.diag(r, c);
      }
      for (std::uint32_t j : lower_nbr[i]) {
        const MatD& B =
            row.blocks[find_position(i, j)];  // Ω_ij; column c of m_i, rows of m_j: (Ω_ji)(r, c) = Ω_ij(c, r)
        const auto oj = static_cast<int>(offset(j));
        for (int r = 0; r < D; ++r) {
          inner[p] = oj + r;
          values[p++] = B(c, r);
        }
      }
    }
  }
  Eigen::Map<const Eigen::SparseMatrix<double>> M(n, n, outer[n], outer.data(), inner.data(), values.data());
  return Eigen::SparseMatrix<double>(M);
}

template <int D>
void BlockSparseInformation<D>::multiply(const Eigen::VectorXd& x, Eigen::VectorXd& y) const {
  y.resize(static_cast<Eigen::Index>(dim()));
  const Eigen::Vector3d x_r = x.head<3>();
  Eigen::Vector3d y_r = pose_ * x_r;
  for (std::uint32_t i = 0; i < rows_.size(); ++i) {
    const Row& row = rows_[i];
    const auto oi = static_cast<Eigen::Index>(offset(i));
    VecD s = row.diag * x.segment<D>(oi);
    for (std::size_t k = 0; k < row.nbr.size(); ++k)
      s.noalias() += row.blocks[k] * x.segment<D>(static_cast<Eigen::Index>(offset(row.nbr[k])));
    if (row.pose_slot != kNone) {
      const Mat3D& B = pose_blocks_[row.pose_slot];  // Ω_ri
      s.noalias() += B.transpose() * x_r;
      y_r.noalias() += B * x.segment<D>(oi);
    }
    y.segment<D>(oi) = s;
  }
  y.head<3>() = y_r;
}

template <int D>
Eigen::MatrixXd BlockSparseInformation<D>::to_dense() const {
  const auto n = static_cast<Eigen::Index>(dim());
  Eigen::MatrixXd M = Eigen::MatrixXd::Zero(n, n);
  for (const auto& e : triplets()) M(e.row(), e.col()) += e.value();
  return M;
}

template <int D>
std::size_t BlockSparseInformation<D>::memory_bytes() const {
  std::size_t b = rows_.capacity() * sizeof(Row) + pose_nbr_.capacity() * sizeof(std::uint32_t) +
                  pose_blocks_.capacity() * sizeof(Mat3D);
  for (const auto& r : rows_) b += r.nbr.capacity() * 2 * sizeof(std::uint32_t) + r.blocks.capacity() * sizeof(MatD);
  return b;
}

template class BlockSparseInformation<2>;
template class BlockSparseInformation<3>;
template class BlockSparseInformation<6>;

}  // namespace dvslam::estimation
