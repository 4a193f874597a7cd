#pragma once
/// The common machinery of the covariance-form SLAM filters (EKF, SVSF, ASVSF; ALGORITHMS.md §5):
/// prediction (§5.1, identical for the three), sequential updates one landmark at a time with
/// landmark initialization (§6), data association (known ids, or Mahalanobis nearest neighbour with a
/// χ² gate, §5.1), read-out, snapshots. A concrete filter supplies only its correction step.
///
/// Efficiency: the Jacobian H of one observation has two non-zero blocks (pose, landmark j), so
/// P Hᵀ costs O(n·m), the EKF/ASVSF covariance update O(n²·m) and the SVSF update with the basic
/// pseudo-inverse O(n·m) (its gain has only pose and landmark rows). Nothing is O(n³).
#include <array>
#include <memory>

#include "dvslam/estimation/filter.hpp"
#include "dvslam/estimation/slam_state.hpp"

namespace dvslam::estimation {

class CovarianceSlamFilter : public SlamFilter {
 public:
  /// `model` is used to initialize new landmarks and to update landmarks of its kind.
  CovarianceSlamFilter(std::shared_ptr<const MeasurementModel> model, FilterOptions options);

  void initialize(const core::Pose2& r0, const Eigen::Matrix3d& P0) override;
  void predict(const Control& u) override;
  UpdateReport update(const std::vector<Observation>& observations) override;

  core::Pose2 pose() const override { return state_.pose(); }
  Eigen::Matrix3d pose_covariance() const override { return state_.pose_covariance(); }
  std::size_t num_landmarks() const override { return state_.num_landmarks(); }
  bool has_landmark(std::uint64_t id) const override { return state_.find(id) >= 0; }
  std::vector<std::uint64_t> landmark_ids() const override;
  std::optional<LandmarkEstimate> landmark(std::uint64_t id) const override;
  std::vector<LandmarkEstimate> landmarks() const override;
  std::optional<Innovation> innovation(const Observation& obs, std::uint64_t id) const override;

  /// mean = X, dense = P, landmarks = slots; extra = [2 (format), filter time (s), next auto-id offset,
  /// last update time of each landmark (s)..., the propagated pose (x, y, θ), each landmark's first
  /// estimate...]. Format 1 (without the last two) is still read.
  FilterSnapshot snapshot() const override;
  /// Throws std::invalid_argument when the snapshot is of another filter kind or inconsistent.
  void restore(const FilterSnapshot& snapshot) override;
  const MeasurementModel& model() const override { return *model_; }
  std::size_t remove_landmarks(const std::vector<std::uint64_t>& ids) override { return state_.remove_landmarks(ids); }
  bool insert_landmark(const LandmarkEstimate& l) override {
    return state_.insert_landmark(l.id, l.kind, l.mean, l.covariance, l.observations) >= 0;
  }
  bool supports_archiving() const override { return true; }
  bool add_landmark_noise(std::uint64_t id, const MatX6& Q) override;

  // ---- beyond the SlamFilter interface ----
  /// The state (mean, covariance, landmark slots) for diagnostics and tests.
  const CovarianceSlamState& state() const { return state_; }
  const FilterOptions& options() const { return opt_; }
  /// Use `model` to update landmarks of its kind (e.g. XYZ landmarks converted from inverse depth,
  /// observed through the same monocular pixel model, §4.2). The construction model stays the one
  /// used to initialize landmarks.
  void set_model_for_kind(std::shared_ptr<const MeasurementModel> model);
  /// Re-parameterization hook (§4.2): converts landmark `id` in place (mean, J = ∂new/∂old). Resets its
  /// SVSF memory ē_j. Returns false when the id is unknown, the sizes disagree or no model is
  /// registered for the new kind.
  bool reparameterize_landmark(std::uint64_t id, LandmarkKind kind, const VecX6& mean, const MatX6& J);
  /// Filter time: the sum of the predicted intervals (s).
  double time() const { return time_; }

 protected:
  /// The linearization of one observation of landmark slot `index` at the current mean.
  struct Linearization {
    int index{-1};
    VecX6 z_hat;        ///< h(X⁻)
    VecX6 e;            ///< z − h(X⁻), angles wrapped
    MatX3 H_r;          ///< ∂h/∂r (m×3)
    MatX6 H_m;          ///< ∂h/∂m_j (m×d)
    MatX6 HPHt;         ///< H P Hᵀ (m×m)
    MatX6 S;            ///< H P Hᵀ + R
    Eigen::MatrixXd PHt;  ///< P Hᵀ (n×m); filled only when requested
    double mahalanobis2{0.0};
  };

  /// The filter-specific correction with one observation of an existing landmark (§5.1-5.3). Returns
  /// false when it cannot be applied (e.g. singular S); the state must then be unchanged.
  virtual bool correct(const Observation& obs, Linearization& lin, UpdateReport& report) = 0;

  /// h(r, m) of landmark slot `index` and its Jacobians by the filter's rule (latest estimate, FEJ or
  /// OC: the Jacobians of FEJ do not depend on (r, m)); empty when unobservable or not finite.
  std::optional<VecX6> predict_at(int index, const core::Pose2& r, const VecX6& m, MatX3& H_r, MatX6& H_m) const;
  /// Fills lin (PHt too when `with_PHt`); false when the landmark is not observable from the pose.
  bool linearize(int index, const Observation& obs, bool with_PHt, Linearization& lin) const;
  /// The measurement model for a landmark kind (nullptr when none).
  const MeasurementModel* model_for(LandmarkKind kind) const;

  /// X ← X + dX, θ wrapped.
  void add_to_mean(const Eigen::VectorXd& dX);
  /// X ← X + dX on the pose and landmark rows of lin only (local correction).
  void add_to_mean_local(const Linearization& lin, const VecX6& dX_r, const VecX6& dX_m);

  /// Joseph-form update P ← (I − K H) P (I − K H)ᵀ + K R Kᵀ for a dense gain K (n×m), expanded to
  /// P − K Wᵀ − W Kᵀ with W = P Hᵀ − ½ K S (exactly the Joseph product for any K, symmetric by
  /// construction, O(n² m)).
  void joseph_update_dense(const Eigen::MatrixXd& K, const Linearization& lin);
  /// The same for a gain with non-zero rows only on the pose (K_r, 3×m) and landmark j (K_m, d×m):
  /// O(n m).
  void joseph_update_local(const MatX6& K_r, const MatX6& K_m, const Linearization& lin);

  /// Re-computes z − h(X) for the current mean (the a posteriori error ē_j); empty when unobservable.
  VecX6 posterior_error(const Observation& obs, int index) const;
  /// ē_j of a landmark for the next update: the stored one, or zero when it is new or was not updated
  /// for more than `reacquire_after_s` of filter time (§5.2 "0 when new/re-acquired").
  VecX6 memory_error(int index, int m, double reacquire_after_s) const;

  std::shared_ptr<const MeasurementModel> model_;
  std::array<std::shared_ptr<const MeasurementModel>, 7> models_by_kind_{};
  FilterOptions opt_;
  UnicycleModel motion_;
  CovarianceSlamState state_;
  /// The pose of the last prediction before any update (p_k|k−1: the linearization point of FEJ).
  core::Pose2 propagated_pose_;
  double time_{0.0};
  std::uint64_t next_auto_id_;
  std::array<double, 7> gate_{};  ///< χ²(m, association_gate_probability) for m = 1..6
};

}  // namespace dvslam::estimation
