#pragma once
/// The exact extended information filter (EIF) over the full SLAM state (ALGORITHMS.md §5.4; PR
/// tables 3.6 and 12.2 without sparsification): Ω = P⁻¹ and ξ = Ω μ as dense matrices. It is the
/// reference the SEIF is tested against, and is algebraically the EKF of §5.1 in information form: the
/// same sequential, one-landmark-at-a-time update, re-linearized at the exactly recovered mean after
/// every observation. Id-less observations are associated per frame before the updates, like the EKF
/// (associate_nearest_neighbour, data_association.hpp). Cost: O(n²) per motion update, O(n³) per
/// observation (μ = Ω⁻¹ ξ from a dense Cholesky factor of Ω, refactored after each motion update and
/// rank-updated by each observation; the covariance for marginals is computed once per state change
/// and cached) — a reference for small maps, not a scalable filter (that is the SEIF, seif.hpp).
#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <unordered_map>
#include <vector>

#include "dvslam/core/config.hpp"
#include "dvslam/estimation/filter.hpp"

namespace dvslam::estimation {

/// The EIF has no options of its own (the common FilterOptions are the constructor's): load() reads no
/// key, so any key is reported by finish().
struct EifOptions {
  template <class V>
  void fields(V& /*v*/) {}
  void load(core::ConfigNode& /*n*/) {}
};

class Eif final : public SlamFilter {
 public:
  /// Throws std::invalid_argument when `model` is null, core::ConfigError when options are invalid.
  Eif(std::shared_ptr<const MeasurementModel> model, FilterOptions common = {}, EifOptions options = {});

  std::string kind() const override { return "eif"; }
  void initialize(const core::Pose2& r0, const Eigen::Matrix3d& P0) override;
  void predict(const Control& u) override;
  UpdateReport update(const std::vector<Observation>& observations) override;
  core::Pose2 pose() const override;
  Eigen::Matrix3d pose_covariance() const override;
  std::size_t num_landmarks() const override { return slots_.size(); }
  bool has_landmark(std::uint64_t id) const override { return index_.count(id) != 0; }
  std::vector<std::uint64_t> landmark_ids() const override;
  std::optional<LandmarkEstimate> landmark(std::uint64_t id) const override;
  std::vector<LandmarkEstimate> landmarks() const override;
  std::optional<Innovation> innovation(const Observation& obs, std::uint64_t id) const override;
  FilterSnapshot snapshot() const override;
  /// Throws std::invalid_argument when the snapshot is not an EIF snapshot of this model's dimensions.
  void restore(const FilterSnapshot& snapshot) override;
  const MeasurementModel& model() const override { return *model_; }
  /// The landmark random walk Σ_bb += Q in information form: Ω' = Ω − C F Cᵀ, ξ' = ξ − C F ξ_b with
  /// C = Ω_{:,b}, F = (I + Q Ω_bb)⁻¹ Q = (Ω_bb + Q⁻¹)⁻¹; the mean is unchanged. O(n²).
  bool add_landmark_noise(std::uint64_t id, const MatX6& Q) override;

  /// The information matrix Ω (n×n), the information vector ξ and the mean μ (state order).
  const Eigen::MatrixXd& information_matrix() const { return Omega_; }
  const Eigen::VectorXd& information_vector() const { return xi_; }
  const Eigen::VectorXd& mean_vector() const { return mu_; }
  /// The full covariance P = Ω⁻¹ (O(n³) once per state change, then cached).
  const Eigen::MatrixXd& covariance() const;
  const EifOptions& options() const { return opt_; }
  const FilterOptions& common_options() const { return common_; }

 private:
  struct Slot {
    std::uint64_t id{0};
    std::uint32_t observations{0};
  };
  long offset(std::size_t i) const { return 3 + static_cast<long>(i) * d_; }
  /// μ = Ω⁻¹ ξ by dense Cholesky; wraps θ (adjusting ξ). False when Ω is not positive definite.
  bool recover_mean();
  /// Wraps μ_θ to (-π, π] and shifts ξ by Ω Δμ so that ξ = Ω μ still holds.
  void wrap_heading();
  /// Joint covariance of (r, m_i) (3+d square), from the cached P.
  Eigen::MatrixXd joint_covariance(std::size_t i) const;
  /// With `via_factor`, H P Hᵀ comes from one triangular solve with the Cholesky factor (O(n² z)) instead
  /// of the full covariance (O(n³), cached).
  std::optional<Innovation> innovation_at(const Observation& obs, std::size_t i, MatX3* H_r, MatX6* H_m,
                                          bool via_factor) const;
  /// The Cholesky factor of Ω (computed when stale).
  const Eigen::LLT<Eigen::MatrixXd>& factor() const;
  void changed() {
    P_valid_ = false;
    llt_valid_ = false;
  }
  bool update_landmark(const Observation& obs, std::size_t i, const MatX3& H_r, const MatX6& H_m, const VecX6& e);
  bool add_landmark(const Observation& obs, std::uint64_t id);

  FilterOptions common_;
  EifOptions opt_;
  std::shared_ptr<const MeasurementModel> model_;
  UnicycleModel motion_;
  int d_;
  double gate_;  // χ²(z_dim, gate probability)
  Eigen::MatrixXd Omega_;
  Eigen::VectorXd xi_;
  Eigen::VectorXd mu_;
  std::vector<Slot> slots_;
  std::unordered_map<std::uint64_t, std::size_t> index_;
  std::uint64_t next_auto_id_;
  mutable Eigen::MatrixXd P_cache_;
  mutable bool P_valid_{false};
  mutable Eigen::LLT<Eigen::MatrixXd> llt_;
  mutable bool llt_valid_{false};
};

}  // namespace dvslam::estimation
