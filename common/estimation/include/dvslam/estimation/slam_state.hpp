#pragma once
/// The covariance-form SLAM state shared by EKF-, SVSF- and ASVSF-SLAM (ALGORITHMS.md §5):
/// X = (r, m_1 … m_N) with r = (x, y, θ) in W (m, m, rad) and landmarks of dimension 2, 3 or 6 in
/// their own parameterization (§4), and the joint covariance P (n×n).
///
/// Layout: the pose occupies X[0..3); landmark j occupies X[offset_j, offset_j + dim_j) in the order
/// landmarks were added. A landmark may be re-parameterized in place (e.g. inverse depth → XYZ, §4.2),
/// which changes its dimension and shifts the offsets of the landmarks after it.
///
/// Storage: P lives in the top-left n×n corner of a buffer whose capacity is a deterministic function
/// of n (amortized growth when landmarks are added). Because capacity depends only on n, a restored
/// state has exactly the same memory layout as the original, so the floating-point operations that
/// follow are identical (bit-exact resume from a snapshot).
#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <unordered_map>
#include <vector>

#include "dvslam/core/pose2.hpp"
#include "dvslam/estimation/measurement_models.hpp"
#include "dvslam/estimation/types.hpp"

namespace dvslam::estimation {

/// One landmark of the state.
struct LandmarkSlot {
  std::uint64_t id{0};
  LandmarkKind kind{LandmarkKind::kPoint3};
  int offset{0};  ///< index of its first coordinate in X
  int dim{3};     ///< number of coordinates (2, 3 or 6)
  std::uint32_t observations{0};
  /// SVSF/ASVSF: a posteriori measurement error ē_j = z − h(X⁺) of its last update (§5.2); empty when
  /// the landmark is new or was re-acquired.
  VecX6 posterior_error;
  /// Filter time (s, sum of predicted intervals) of its last update; used to decide re-acquisition.
  double last_update_time{0.0};
  bool active{true};
  /// First-estimate Jacobians: the landmark's mean when it entered the state (initialization,
  /// re-insertion or re-parameterization); empty when unused.
  VecX6 first_estimate;
};

class CovarianceSlamState {
 public:
  /// Pose r0 with covariance P0, empty map.
  void reset(const core::Pose2& r0, const Eigen::Matrix3d& P0);

  /// n = 3 + Σ dim_j.
  int dim() const { return n_; }
  int capacity() const { return static_cast<int>(P_buf_.rows()); }

  /// The state mean X (n) and covariance P (n×n), as views into the storage.
  Eigen::VectorBlock<Eigen::VectorXd> X() { return X_buf_.head(n_); }
  Eigen::VectorBlock<const Eigen::VectorXd> X() const { return X_buf_.head(n_); }
  Eigen::Block<Eigen::MatrixXd> P() { return P_buf_.topLeftCorner(n_, n_); }
  Eigen::Block<const Eigen::MatrixXd> P() const { return P_buf_.topLeftCorner(n_, n_); }

  core::Pose2 pose() const { return {X_buf_(0), X_buf_(1), X_buf_(2)}; }
  /// Writes the pose (θ wrapped to (-π, π]).
  void set_pose(const core::Pose2& r);
  Eigen::Matrix3d pose_covariance() const { return P_buf_.topLeftCorner<3, 3>(); }

  /// Motion update of the pose block (§5.1): r ← r_new; P_rr ← F_r P_rr F_rᵀ + Q; P_r,m ← F_r P_r,m.
  /// O(n).
  void apply_motion(const core::Pose2& r_new, const Eigen::Matrix3d& F_r, const Eigen::Matrix3d& Q);

  // ---- landmarks ----
  std::size_t num_landmarks() const { return slots_.size(); }
  const std::vector<LandmarkSlot>& slots() const { return slots_; }
  /// Index of landmark `id` in slots(), or -1.
  int find(std::uint64_t id) const;
  LandmarkSlot& slot(int index) { return slots_[static_cast<std::size_t>(index)]; }
  const LandmarkSlot& slot(int index) const { return slots_[static_cast<std::size_t>(index)]; }
  VecX6 landmark_mean(int index) const;
  MatX6 landmark_covariance(int index) const;

  /// Appends a landmark initialized by the inverse observation model (§3.1, §6):
  /// m = init.m; P_mm = G_r P_rr G_rᵀ + G_z R G_zᵀ + P_extra; P_m,· = G_r P_r,·. Returns its index.
  /// Precondition: `id` is not in the state (checked: returns -1 if it is) and the sizes agree.
  int add_landmark(std::uint64_t id, LandmarkKind kind, const LandmarkInit& init, const MatX6& R);

  /// Re-parameterizes landmark `id` in place (§4.2 inverse depth → XYZ): m ← new_mean,
  /// P_mm ← J P_mm Jᵀ, P_m,· ← J P_m,· with J = ∂new/∂old (new_dim × old_dim). Landmarks after it move
  /// when the dimension changes. Returns false (state unchanged) when the id is unknown or sizes are
  /// inconsistent.
  bool reparameterize(std::uint64_t id, LandmarkKind new_kind, const VecX6& new_mean, const MatX6& J);

  /// Removes landmarks (exact marginalization: their rows and columns are dropped). O(n²). Returns
  /// the number removed (unknown ids are ignored).
  std::size_t remove_landmarks(const std::vector<std::uint64_t>& ids);
  /// Appends a landmark with mean m and covariance P_mm, uncorrelated with the rest (P_m,· = 0).
  /// Returns its index, or -1 when the id is present or the sizes disagree.
  int insert_landmark(std::uint64_t id, LandmarkKind kind, const VecX6& m, const MatX6& P_mm, std::uint32_t observations);

  /// Make P exactly symmetric (P ← (P + Pᵀ)/2). O(n²).
  void symmetrize();

  /// Replaces everything (restore from a snapshot). Returns false when the sizes are inconsistent.
  bool assign(const Eigen::VectorXd& X, const Eigen::MatrixXd& P, std::vector<LandmarkSlot> slots);

 private:
  /// The capacity used for a state of dimension n (deterministic, ≥ n).
  static int capacity_for(int n);
  /// Resizes the storage to capacity_for(n), keeping the top-left min(n_, n) block.
  void resize_storage(int n);
  void rebuild_index();

  int n_{3};
  Eigen::VectorXd X_buf_{Eigen::VectorXd::Zero(capacity_for(3))};
  Eigen::MatrixXd P_buf_{Eigen::MatrixXd::Zero(capacity_for(3), capacity_for(3))};
  std::vector<LandmarkSlot> slots_;
  std::unordered_map<std::uint64_t, int> index_;
};

}  // namespace dvslam::estimation
