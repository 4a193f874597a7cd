#pragma once
/// Block-sparse storage of a SLAM information matrix Ω over X = (r, m_1 … m_N) (ALGORITHMS.md §5.4).
///
/// Layout (state order: the 3 pose entries, then landmark i at 3 + D·i):
///   - the 3×3 pose block Ω_rr;
///   - one D×D diagonal block Ω_ii per landmark;
///   - landmark–landmark blocks Ω_ij in per-landmark adjacency lists; both directions are stored (row i
///     holds Ω_ij, row j holds Ω_ji = Ω_ijᵀ, each knows the position of its mirror) so that a row's
///     non-zeros are read without a search;
///   - pose–landmark blocks Ω_ri (3×D) only for the landmarks linked to the pose, kept in a small
///     "pose link" list (SEIF: exactly the active landmarks, whose count is bounded by A).
/// Nothing here is O(N): adding a landmark, reading/updating a block or a row costs O(degree).
/// No dense n×n matrix is ever formed, except by to_dense() (tests, small problems).
#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <cstdint>
#include <limits>
#include <utility>
#include <vector>

namespace dvslam::estimation {

template <int D>
class BlockSparseInformation {
 public:
  using MatD = Eigen::Matrix<double, D, D>;
  using Mat3D = Eigen::Matrix<double, 3, D>;
  using VecD = Eigen::Matrix<double, D, 1>;
  static constexpr std::uint32_t kNone = std::numeric_limits<std::uint32_t>::max();

  void clear() {
    pose_.setZero();
    rows_.clear();
    pose_nbr_.clear();
    pose_blocks_.clear();
  }
  void reserve(std::size_t n) { rows_.reserve(n); }

  /// Appends landmark N (zero diagonal block, no links) and returns its index.
  std::uint32_t add_landmark() {
    rows_.emplace_back();
    rows_.back().diag.setZero();
    return static_cast<std::uint32_t>(rows_.size() - 1);
  }
  std::size_t num_landmarks() const { return rows_.size(); }
  /// Dimension n = 3 + D·N of the state.
  std::size_t dim() const { return 3 + D * rows_.size(); }
  static std::size_t offset(std::uint32_t i) { return 3 + static_cast<std::size_t>(D) * i; }

  // ---- pose block ----
  Eigen::Matrix3d& pose() { return pose_; }
  const Eigen::Matrix3d& pose() const { return pose_; }

  // ---- diagonal landmark blocks ----
  MatD& diag(std::uint32_t i) { return rows_[i].diag; }
  const MatD& diag(std::uint32_t i) const { return rows_[i].diag; }

  // ---- landmark–landmark blocks ----
  std::size_t degree(std::uint32_t i) const { return rows_[i].nbr.size(); }
  /// The k-th neighbour of landmark i and the block Ω_{i,neighbour}.
  std::uint32_t neighbor(std::uint32_t i, std::size_t k) const { return rows_[i].nbr[k]; }
  const MatD& link(std::uint32_t i, std::size_t k) const { return rows_[i].blocks[k]; }
  /// Position of j in row i's adjacency list, or kNone.
  std::uint32_t find_position(std::uint32_t i, std::uint32_t j) const {
    const auto& nb = rows_[i].nbr;
    for (std::size_t k = 0; k < nb.size(); ++k)
      if (nb[k] == j) return static_cast<std::uint32_t>(k);
    return kNone;
  }
  /// Ω_ij (i ≠ j) or nullptr when the two landmarks are not linked.
  const MatD* find(std::uint32_t i, std::uint32_t j) const {
    const std::uint32_t k = find_position(i, j);
    return k == kNone ? nullptr : &rows_[i].blocks[k];
  }
  /// Ω_ij += delta and Ω_ji += deltaᵀ (i ≠ j); creates the link if absent.
  void add_link(std::uint32_t i, std::uint32_t j, const MatD& delta) {
    std::uint32_t k = find_position(i, j);
    if (k == kNone) k = create_link(i, j);
    rows_[i].blocks[k] += delta;
    rows_[j].blocks[rows_[i].mirror[k]] += delta.transpose();
  }
  /// Number of stored landmark–landmark blocks (each pair counted once).
  std::size_t num_links() const {
    std::size_t s = 0;
    for (const auto& r : rows_) s += r.nbr.size();
    return s / 2;
  }

  // ---- pose–landmark blocks (only for landmarks linked to the pose) ----
  std::size_t num_pose_links() const { return pose_nbr_.size(); }
  std::uint32_t pose_link_landmark(std::size_t s) const { return pose_nbr_[s]; }
  /// Ω_{r,i} of the s-th pose link.
  Mat3D& pose_link(std::size_t s) { return pose_blocks_[s]; }
  const Mat3D& pose_link(std::size_t s) const { return pose_blocks_[s]; }
  /// The slot of landmark i in the pose-link list, or kNone.
  std::uint32_t pose_slot(std::uint32_t i) const { return rows_[i].pose_slot; }
  bool linked_to_pose(std::uint32_t i) const { return rows_[i].pose_slot != kNone; }
  /// Links landmark i to the pose with a zero block (no-op when linked); returns its slot.
  std::uint32_t link_pose(std::uint32_t i) {
    if (rows_[i].pose_slot != kNone) return rows_[i].pose_slot;
    rows_[i].pose_slot = static_cast<std::uint32_t>(pose_nbr_.size());
    pose_nbr_.push_back(i);
    pose_blocks_.push_back(Mat3D::Zero());
    return rows_[i].pose_slot;
  }
  /// Removes the pose link of landmark i (its block is dropped: the caller must have made it zero).
  /// The remaining links keep their relative order.
  void unlink_pose(std::uint32_t i) {
    const std::uint32_t s = rows_[i].pose_slot;
    if (s == kNone) return;
    pose_nbr_.erase(pose_nbr_.begin() + s);
    pose_blocks_.erase(pose_blocks_.begin() + s);
    rows_[i].pose_slot = kNone;
    for (std::size_t t = s; t < pose_nbr_.size(); ++t) rows_[pose_nbr_[t]].pose_slot = static_cast<std::uint32_t>(t);
  }

  /// Removes the landmarks with drop[i] set and renumbers the others in order (landmark i becomes
  /// new_index[i]; dropped ones map to kNone): their diagonal blocks and every link to them go, the
  /// mirrors of the remaining links are rebuilt. O(nnz). A dropped landmark must not be linked to the
  /// pose (throws std::logic_error): the caller marginalizes it first (Seif: sparsify, then the Schur
  /// complement onto its neighbours), after which its links carry no information the rest needs.
  std::vector<std::uint32_t> remove_landmarks(const std::vector<bool>& drop);

  // ---- products over one row (coordinate descent, §5.4 mean recovery) ----
  /// Σ_{k≠i} Ω_ik μ_k over landmark i's row (the pose term included when i is linked to it).
  VecD off_diagonal_product(std::uint32_t i, const Eigen::Vector3d& mu_r, const std::vector<VecD>& mu) const {
    const Row& row = rows_[i];
    VecD s = VecD::Zero();
    for (std::size_t k = 0; k < row.nbr.size(); ++k) s.noalias() += row.blocks[k] * mu[row.nbr[k]];
    if (row.pose_slot != kNone) s.noalias() += pose_blocks_[row.pose_slot].transpose() * mu_r;
    return s;
  }
  /// Σ_i Ω_ri μ_i over the pose row.
  Eigen::Vector3d pose_off_diagonal_product(const std::vector<VecD>& mu) const {
    Eigen::Vector3d s = Eigen::Vector3d::Zero();
    for (std::size_t t = 0; t < pose_nbr_.size(); ++t) s.noalias() += pose_blocks_[t] * mu[pose_nbr_[t]];
    return s;
  }

  /// y = Ω x over the whole state (x and y in state order, size dim(); y is resized): one pass over the
  /// stored blocks, O(nnz), no matrix formed. The product of the matrix-free conjugate gradients of the
  /// SEIF's exact mean recovery (seif_recovery.cpp). x and y must not alias.
  void multiply(const Eigen::VectorXd& x, Eigen::VectorXd& y) const;

  // ---- export / import ----
  /// Every stored entry (both triangles, zeros inside stored blocks included), in a canonical order:
  /// pose row (pose block, then pose links in slot order), then per landmark: its pose-link column
  /// block, its diagonal block, its landmark links in adjacency order. from_triplets() rebuilds the
  /// exact same storage (including adjacency and pose-link order) from this list.
  std::vector<Eigen::Triplet<double>> triplets() const;
  /// Rebuilds the storage of `num_landmarks` landmarks from triplets in the order of triplets(); a
  /// block exists when any of its entries is listed (zero or not). Returns false (and leaves the
  /// storage cleared) when an entry is outside the state or the block structure is not symmetric.
  bool from_triplets(std::size_t num_landmarks, const std::vector<Eigen::Triplet<double>>& t);
  /// Ω as an Eigen sparse matrix (both triangles).
  Eigen::SparseMatrix<double> to_sparse() const;
  /// The lower triangle of Ω only (row ≥ column), built directly in compressed column form: the input of
  /// a sparse Cholesky (Eigen::SimplicialLLT<..., Lower>) for exact recovery. O(nnz).
  Eigen::SparseMatrix<double> to_sparse_lower() const;
  /// Ω as a dense matrix (tests and small problems only: O(n²) memory).
  Eigen::MatrixXd to_dense() const;
  /// Approximate heap bytes held (for diagnostics).
  std::size_t memory_bytes() const;

 private:
  struct Row {
    MatD diag;
    std::vector<std::uint32_t> nbr;     // neighbour landmark indices
    std::vector<std::uint32_t> mirror;  // position of this row in the neighbour's list
    std::vector<MatD> blocks;           // Ω_{i, nbr[k]}
    std::uint32_t pose_slot{kNone};
  };
  std::uint32_t create_link(std::uint32_t i, std::uint32_t j) {
    Row& a = rows_[i];
    Row& b = rows_[j];
    const auto ka = static_cast<std::uint32_t>(a.nbr.size());
    const auto kb = static_cast<std::uint32_t>(b.nbr.size());
    a.nbr.push_back(j);
    a.mirror.push_back(kb);
    a.blocks.push_back(MatD::Zero());
    b.nbr.push_back(i);
    b.mirror.push_back(ka);
    b.blocks.push_back(MatD::Zero());
    return ka;
  }

  Eigen::Matrix3d pose_{Eigen::Matrix3d::Zero()};
  std::vector<Row> rows_;
  std::vector<std::uint32_t> pose_nbr_;
  std::vector<Mat3D> pose_blocks_;
};

extern template class BlockSparseInformation<2>;
extern template class BlockSparseInformation<3>;
extern template class BlockSparseInformation<6>;

}  // namespace dvslam::estimation
