#pragma once
// The SEIF's implementation (Seif::Impl, seif.hpp), shared by its source files; not part of the public API.
//   seif.cpp                 the filter: options, lifecycle, motion and measurement updates, augmentation,
//                            landmark removal / insertion / random walk (archiving), Seif's dispatch
//   seif_sparsification.cpp  PR's sparsification and the ESEIF's relocalization
//   seif_recovery.cpp        mean recovery (amortized; exact by CG or Cholesky) and covariance recovery
//   seif_association.cpp     data association and the spatial grid over the landmark means
//   seif_snapshot.cpp        snapshots and the state queries
#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <optional>
#include <tuple>
#include <unordered_map>
#include <vector>

#include "dvslam/estimation/block_sparse.hpp"
#include "dvslam/estimation/seif.hpp"

namespace dvslam::estimation {

// ---------------------------------------------------------------------------------------------------
// The implementation, templated on the landmark dimension D so that every block is fixed-size.
// ---------------------------------------------------------------------------------------------------
struct Seif::Impl {
  virtual ~Impl() = default;
  virtual void initialize(const core::Pose2& r0, const Eigen::Matrix3d& P0) = 0;
  virtual void predict(const Control& u) = 0;
  virtual UpdateReport update(const std::vector<Observation>& observations) = 0;
  virtual core::Pose2 pose() const = 0;
  virtual Eigen::Matrix3d pose_covariance() const = 0;
  virtual std::size_t num_landmarks() const = 0;
  virtual bool has_landmark(std::uint64_t id) const = 0;
  virtual std::vector<std::uint64_t> landmark_ids() const = 0;
  virtual std::optional<LandmarkEstimate> landmark(std::uint64_t id) const = 0;
  virtual std::vector<LandmarkEstimate> landmarks() const = 0;
  virtual std::optional<Innovation> innovation(const Observation& obs, std::uint64_t id) const = 0;
  virtual FilterSnapshot snapshot() const = 0;
  virtual void restore(const FilterSnapshot& s) = 0;
  virtual bool recover_mean_exact() = 0;
  virtual void recover_mean_amortized(int sweeps, int batch) = 0;
  virtual void recover_active_joint() = 0;
  virtual std::uint64_t observe(const Observation& obs) = 0;
  virtual void sparsify(const std::vector<std::uint64_t>& ids) = 0;
  virtual std::size_t remove_landmarks(const std::vector<std::uint64_t>& ids) = 0;
  virtual bool insert_landmark(const LandmarkEstimate& landmark) = 0;
  virtual bool add_landmark_noise(std::uint64_t id, const MatX6& Q) = 0;
  virtual std::vector<std::uint64_t> active_ids() const = 0;
  virtual Eigen::SparseMatrix<double> information_matrix() const = 0;
  virtual Eigen::VectorXd information_vector() const = 0;
  virtual Eigen::VectorXd mean_vector() const = 0;
  virtual SeifStats stats() const = 0;
};

namespace seif_detail {

inline constexpr std::uint32_t kNone = std::numeric_limits<std::uint32_t>::max();

/// The landmark block sizes D of the measurement models (Seif::Seif dispatches on them, seif.cpp). Every
/// source file explicitly instantiates the members it defines for each of them: X(2) X(3) X(6).
#define DVSLAM_SEIF_FOR_EACH_D(X) X(2) X(3) X(6)

template <int D>
class SeifCore final : public Seif::Impl {
 public:
  using Info = BlockSparseInformation<D>;
  using MatD = Eigen::Matrix<double, D, D>;
  using Mat3D = Eigen::Matrix<double, 3, D>;
  using VecD = Eigen::Matrix<double, D, 1>;

  /// The association decided for one observation of a frame.
  struct Assigned {
    std::uint32_t index{kNone};  // the landmark (kNone: a new landmark / unknown id)
    double mahalanobis2{std::numeric_limits<double>::quiet_NaN()};
  };

  SeifCore(const FilterOptions& common, const SeifOptions& opt, const MeasurementModel& model);

  // ---- the filter (seif.cpp) ----
  void initialize(const core::Pose2& r0, const Eigen::Matrix3d& P0) override;
  void predict(const Control& u) override;
  UpdateReport update(const std::vector<Observation>& observations) override;
  std::uint64_t observe(const Observation& obs) override;
  std::size_t remove_landmarks(const std::vector<std::uint64_t>& ids) override;
  bool insert_landmark(const LandmarkEstimate& est) override;
  bool add_landmark_noise(std::uint64_t id, const MatX6& Qin) override;

  // ---- sparsification (seif_sparsification.cpp) ----
  void sparsify(const std::vector<std::uint64_t>& ids) override;

  // ---- mean and covariance recovery (seif_recovery.cpp) ----
  void recover_mean_amortized(int sweeps, int batch) override;
  void recover_active_joint() override;
  bool recover_mean_exact() override;
  Eigen::Matrix3d pose_covariance() const override;
  std::optional<LandmarkEstimate> landmark(std::uint64_t id) const override;
  std::vector<LandmarkEstimate> landmarks() const override;

  // ---- association (seif_association.cpp) ----
  std::optional<Innovation> innovation(const Observation& obs, std::uint64_t id) const override;

  // ---- queries ----
  core::Pose2 pose() const override { return {mu_r_(0), mu_r_(1), mu_r_(2)}; }
  std::size_t num_landmarks() const override { return mu_.size(); }
  bool has_landmark(std::uint64_t id) const override { return index_.count(id) != 0; }
  Eigen::SparseMatrix<double> information_matrix() const override { return info_.to_sparse(); }
  Eigen::VectorXd information_vector() const override { return full_xi(); }

  // ---- snapshots and state queries (seif_snapshot.cpp) ----
  FilterSnapshot snapshot() const override;
  void restore(const FilterSnapshot& s) override;
  std::vector<std::uint64_t> landmark_ids() const override;
  std::vector<std::uint64_t> active_ids() const override;
  Eigen::VectorXd mean_vector() const override;
  SeifStats stats() const override;

 private:
  static constexpr std::int64_t kNoCell = std::numeric_limits<std::int64_t>::min();
  struct Meta {
    std::uint64_t id{0};
    std::uint32_t observations{0};
    std::int64_t last_seen{0};   // update() count of the last observation
    std::int64_t cell{kNoCell};  // association grid cell of the mean
  };

  void touch() { ++version_; }

  // seif.cpp
  bool linearize(const Observation& obs, std::uint32_t i, MatX3* H_r, MatX6* H_m, VecX6* e) const;
  bool information_update(const Observation& obs, std::uint32_t i, const MatX3& H_r, const MatX6& H_m, const VecX6& e);
  bool add_landmark(const Observation& obs, std::uint64_t id);
  std::uint64_t observe_impl(const Observation& obs, const Assigned& assigned, UpdateReport* rep);
  void gather_neighbours(std::uint32_t b, const std::vector<bool>* gone);
  void schur_onto_neighbours(std::uint32_t b, const MatD& K, const VecD& Kxi);
  // seif_sparsification.cpp
  void sparsify_pr();
  void sparsify_indices(const std::vector<std::uint32_t>& m0);
  std::vector<std::size_t> relocation_candidates(const std::vector<Observation>& observations,
                                                 const std::vector<Assigned>& assigned) const;
  void relocate(const std::vector<Observation>& observations, const std::vector<Assigned>& assigned,
                const std::vector<std::size_t>& held, UpdateReport* rep);
  bool marginalize_pose();
  // seif_recovery.cpp
  bool solve_exact(Eigen::VectorXd* x) const;
  bool solve_cg(const Eigen::VectorXd& b, Eigen::VectorXd* x) const;
  bool pcg(const Eigen::VectorXd& b, Eigen::VectorXd& x) const;
  void wrap_heading();
  void cd_pose();
  void cd_landmark(std::uint32_t i);
  void solve_active_joint();
  Eigen::MatrixXd gather(const std::vector<std::uint32_t>& lms) const;
  Eigen::Matrix<double, 3 + D, 3 + D> blanket_joint(std::uint32_t i) const;
  // seif_association.cpp
  std::vector<Assigned> associate_frame(const std::vector<Observation>& observations) const;
  std::optional<Innovation> innovation_from(const Observation& obs, std::uint32_t i, const MatX3& H_r, const MatX6& H_m,
                                            const VecX6& e) const;
  std::int64_t cell_of(double x, double y) const;
  void rebuild_scratch_and_grid();
  void regrid(std::uint32_t i);
  // seif_snapshot.cpp
  Eigen::VectorXd full_xi() const;
  LandmarkEstimate estimate_base(std::uint32_t i) const;

  const FilterOptions& common_;
  const SeifOptions& opt_;
  const MeasurementModel& model_;
  UnicycleModel motion_;
  double gate_;
  bool exact_;
  bool joint_;
  bool eseif_;
  using Refine = SeifOptions::Refine;
  Refine refine_;

  Info info_;
  Eigen::Vector3d mu_r_{Eigen::Vector3d::Zero()};
  Eigen::Vector3d xi_r_{Eigen::Vector3d::Zero()};
  std::vector<VecD> mu_;
  std::vector<VecD> xi_;
  std::vector<Meta> meta_;
  std::unordered_map<std::uint64_t, std::uint32_t> index_;
  std::unordered_map<std::int64_t, std::vector<std::uint32_t>> grid_;
  std::uint64_t next_auto_id_{0};
  std::int64_t step_{0};
  std::size_t cursor_{0};
  std::uint64_t sparsifications_{0};
  std::uint64_t relocations_{0};

  // Scratch buffers reused across steps (no per-step allocation proportional to N).
  std::vector<Mat3D> phi_, wphi_;
  std::vector<std::uint32_t> order_, lset_, jset_;
  std::vector<std::uint32_t> nbr_;  // remove_landmarks: the neighbours of the landmark marginalized
  std::vector<MatD> nbr_blocks_;    // and their blocks Ω_{j,b}
  std::vector<double> strength_;
  mutable std::vector<std::uint32_t> scratch_pos_;  // landmark → position in a gathered set (kNone)
  mutable std::vector<std::uint32_t> blanket_;
  mutable std::vector<std::tuple<int, double, std::uint32_t>> cand_;
  // Conjugate gradients (pcg): M⁻¹ blocks and the work vectors, O(n), and the counters of SeifStats.
  mutable std::vector<MatD> cg_minv_;
  mutable Eigen::VectorXd cg_r_, cg_z_, cg_p_, cg_q_;
  mutable std::uint64_t exact_cg_{0}, exact_cg_failed_{0}, exact_cholesky_{0};
  mutable int cg_last_iterations_{0};
  mutable double cg_last_residual_{0.0};

  std::uint64_t version_{0};
  mutable std::uint64_t cov_version_{std::numeric_limits<std::uint64_t>::max()};
  mutable Eigen::Matrix3d pose_cov_cache_;
};

}  // namespace seif_detail
}  // namespace dvslam::estimation
