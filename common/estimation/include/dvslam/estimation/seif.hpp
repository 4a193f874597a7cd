#pragma once
/// The sparse extended information filter (SEIF; ALGORITHMS.md §5.4, PR ch. 12, Thrun et al. 2004).
///
/// Ω lives in block-sparse storage (block_sparse.hpp); the pose is linked only to the *active*
/// landmarks, at most `max_active` of them after each update. One time step costs O(A² + K·deg),
/// independent of the map size N:
///   predict(u)     motion update (PR table 12.2) touching the pose and the active landmarks only;
///   update(obs)    amortized mean recovery (pose + active landmarks solved jointly, then a
///                  round-robin batch of K passive landmarks by coordinate descent, PR table 12.5)
///                  → sequential measurement updates
///                  (Ω += Hᵀ R⁻¹ H, ξ += Hᵀ R⁻¹ (z − h(μ̄) + H μ̄)) or landmark initializations →
///                  sparsification (PR table 12.4) of the least recently observed active landmarks.
/// Exact recovery runs on demand: landmarks() (map output), recover_mean_exact(), pose_covariance()
/// (option), and after every information change when `mean_recovery: exact` (a reference mode for
/// tests). The means μ = Ω⁻¹ ξ of a large state (exact_cg_min_dim) come from matrix-free conjugate
/// gradients on the block-sparse Ω (O(nnz) per iteration, O(n) memory); a small state, exact map
/// covariances, pose_covariance() and a failed CG use a sparse Cholesky factorization (O(fill) memory:
/// nearly dense once loop closures couple the map).
/// Data association of id-less observations (per frame, before the updates, one-to-one like the
/// covariance filters) and the optional NIS use the approximate marginal of (pose, landmark) from
/// the landmark's Markov blanket (PR §12.6); candidate landmarks come from a spatial hash grid over
/// the landmark means (O(landmarks nearby), no scan of the map).
///
/// Frames/units: pose (x, y in m, θ in rad) in W; landmarks in the model's parameterization in W.
#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "dvslam/core/config.hpp"
#include "dvslam/core/options.hpp"
#include "dvslam/estimation/filter.hpp"

namespace dvslam::estimation {

struct SeifOptions {
  enum class Deactivation { kRecency, kWeakest };
  enum class Sparsification { kPr, kEseif };
  enum class MeanRecovery { kAmortized, kExact };
  enum class RecoveryBlock { kJoint, kCoordinate };
  enum class Refine { kNone, kCoordinate, kJoint };
  enum class PoseCovariance { kExact, kBlanket };
  static inline const core::EnumNames<Deactivation> kDeactivationNames{{"recency", Deactivation::kRecency},
                                                                       {"weakest", Deactivation::kWeakest}};
  static inline const core::EnumNames<Sparsification> kSparsificationNames{{"pr", Sparsification::kPr},
                                                                           {"eseif", Sparsification::kEseif}};
  static inline const core::EnumNames<MeanRecovery> kMeanRecoveryNames{{"amortized", MeanRecovery::kAmortized},
                                                                       {"exact", MeanRecovery::kExact}};
  static inline const core::EnumNames<RecoveryBlock> kRecoveryBlockNames{{"joint", RecoveryBlock::kJoint},
                                                                         {"coordinate", RecoveryBlock::kCoordinate}};
  static inline const core::EnumNames<Refine> kRefineNames{
      {"none", Refine::kNone}, {"coordinate", Refine::kCoordinate}, {"joint", Refine::kJoint}};
  static inline const core::EnumNames<PoseCovariance> kPoseCovarianceNames{{"exact", PoseCovariance::kExact},
                                                                           {"blanket", PoseCovariance::kBlanket}};

  /// A: active landmarks kept linked to the pose after each update (§5.4: 10..20; 30 by default, issue
  /// 18: with PR's sparsification, 15 made the SEIF overconfident (paper ANEES 4.2 per dof), 25 and 30
  /// do not (0.85 / 0.81, 20 runs); two laps of office_loop: 30 → pose ANEES 8.95, RMSE 0.049 m, 72 ms
  /// a frame with the exact pose covariance; 40 → 8.11, 0.050 m, 80 ms; cost on a 1,000 / 10,000-landmark
  /// stereo world (dvslam-bench-estimators): 80 / 95 µs a step at 30, 143 / 167 at 40, 42 / 51 at 15).
  int max_active{30};
  /// Which active landmarks a sparsification deactivates: "recency" (the least recently observed, PR;
  /// among those last observed in the same step the most weakly linked to the pose, by the normalized
  /// link ‖L_r⁻¹ Ω_ri L_i⁻ᵀ‖_F²) or "weakest" (the most weakly linked, whenever observed).
  Deactivation deactivation{Deactivation::kRecency};
  /// Sparsify (PR table 12.4). Off: nothing is ever deactivated (the SEIF is then an EIF in sparse
  /// storage, the test reference), and max_active is ignored.
  bool sparsify{true};
  /// How the active set is kept at max_active: "pr" (PR table 12.4: the links of the deactivated
  /// landmarks are removed under an assumed conditional independence, which is overconfident: paper
  /// ANEES 4.2) or "eseif" (Walter, Eustice, Leonard 2007, exactly sparse: when a step would leave more
  /// than max_active landmarks active, the step's observations are split: all but
  /// `relocation_landmarks` of them update the filter as usual, the pose is then marginalized out
  /// exactly (Schur complement onto the active landmarks, which leaves no landmark active) and put
  /// back from the held-out observations alone (a flat prior plus their information), so only they
  /// are active afterwards. Nothing is approximated — information is discarded (the pose's prior given
  /// the map), never invented — so the SEIF stays consistent.) PR by default (issue 18, measured): the
  /// ESEIF wins on the paper's simulation (ANEES 1.01 per dof at max_active 20, RMSE 1.11 × the EKF's)
  /// and is the cheapest (31 / 38 µs a step at 1,000 / 10,000 landmarks), but on the visual pipeline,
  /// which relocalizes nearly every frame from 8 of its ~20 stereo points, it is neither accurate nor
  /// consistent: two laps of office_loop, max_active 20 or 40: pose ANEES 42, RMSE 0.36 m (PR, 30:
  /// 8.95, 0.049 m); 60 s with exact means: 15.9, 0.14 m. Why the relocalized pose is overconfident
  /// there is not understood yet.
  Sparsification sparsification{Sparsification::kPr};
  /// ESEIF: observations held out to relocalize the pose (of landmarks already in the map, the most
  /// often observed first; at most max_active). At least 2 (a 3-dof pose from point or range-bearing
  /// observations); a step with fewer such observations, or whose held-out ones do not determine the
  /// pose, is not sparsified. More of them pin the relocalized pose better but fill the active set
  /// sooner (paper, 10 runs, max_active 15: 2 → RMSE 0.18 m, ANEES 4.7; 5 → 0.081, 0.92; 8 → 0.077,
  /// 0.89; 10 → 0.077, 0.90). The ESEIF needs max_active well above the relocation set, or every step
  /// relocalizes and drops its odometry: paper, 50 runs, max_active 15 → RMSE 1.25 × the EKF's,
  /// 20 → 1.11 × (ANEES 1.01 both); a 1,000-landmark stereo world with 15 observations a step
  /// (dvslam-bench-estimators): max_active 20 → 0.88 m, 30 → 0.19 m (PR, 15: 0.31 m; EKF 0.19 m); on
  /// MRCLAM with max_active 5 (range-bearing, a relocalization every step) it is worse than dead
  /// reckoning on robot 4 (2.18 vs 1.83 m; PR 1.38 m): use "pr" there.
  int relocation_landmarks{8};
  /// "amortized" (constant time: coordinate descent on pose + active + batch per update) or "exact"
  /// (sparse Cholesky μ = Ω⁻¹ ξ after every observation: O(fill), a reference mode).
  MeanRecovery mean_recovery{MeanRecovery::kAmortized};
  /// How the amortized recovery treats the pose and the active landmarks: "joint" solves them together
  /// given the passive means (one dense (3 + A·d)² Cholesky: block coordinate descent with the pose and
  /// its Markov blanket as one block, exact when every landmark is active) or "coordinate" (one block
  /// at a time, `recovery_sweeps` sweeps: PR table 12.5).
  RecoveryBlock recovery_block{RecoveryBlock::kJoint};
  /// K: passive landmarks refreshed per update() by coordinate descent, round-robin over the map.
  int recovery_batch{20};
  /// Coordinate-descent sweeps over (pose, active landmarks) per update() ("coordinate" only).
  int recovery_sweeps{2};
  /// After each observation's information update, before the next observation is linearized: "none"
  /// (all observations of a step are linearized at the mean recovered at its start, as PR's SEIF),
  /// "coordinate" (one coordinate-descent step on the observed landmark and the pose) or "joint" (the
  /// joint pose + active solve again; O(A³) per observation). Linearizing a whole step at one mean is
  /// inconsistent when many landmarks are observed at once (paper, 10 runs, no sparsification: ANEES
  /// 1.31 with "none", 0.72 = the EKF's with "coordinate" or "joint").
  Refine refine{Refine::kCoordinate};
  /// Landmarks besides the observed one in a Markov blanket (PR §12.6) for approximate marginals.
  int blanket_max{12};
  /// Compute S and the NIS for every update (costs one blanket marginal per observation); otherwise
  /// only when needed (id-less association, gate_known_ids) and nis_sum stays 0 for known ids.
  bool nis{false};
  /// pose_covariance(): "exact" (sparse Cholesky of Ω, O(fill), cached until the state changes) or
  /// "blanket" (inverse of Ω over the pose and the active landmarks: constant time, overconfident).
  PoseCovariance pose_covariance{PoseCovariance::kExact};
  /// landmarks(): exact marginal covariances (one sparse solve per landmark) up to this many
  /// landmarks; Markov-blanket approximations above it.
  int exact_map_covariance_max{500};
  /// Exact means μ = Ω⁻¹ ξ (recover_mean_exact(), the means of landmarks() when its covariances are not
  /// exact) on a state of at least this many dimensions (3 + d·N): conjugate gradients on Ω, matrix-free
  /// over the block-sparse storage, preconditioned by Ω's block diagonal (the pose block and each
  /// landmark's d×d block), started at the filter's own (amortized) μ. Memory O(n) instead of the
  /// Cholesky factor's O(fill): on a route driven lap after lap the loop closures couple the whole map
  /// and the factor becomes nearly dense (n = 4000: ~100 MB allocated and freed per map publication,
  /// which glibc's heap kept as resident memory in the soak). Below it, and whenever CG fails
  /// (exact_cg_max_iterations reached, or a breakdown: Ω not positive definite), the sparse Cholesky
  /// factorization. 0 = always Cholesky.
  int exact_cg_min_dim{600};
  /// CG convergence: the true relative residual ‖ξ − Ω μ‖₂ / ‖ξ‖₂ (recomputed from Ω, not the
  /// recursively updated one) at most this. The means' error is at most ‖ξ − Ω μ‖₂ / λ_min(Ω)
  /// (λ_min(Ω)⁻¹ = the largest variance of any direction of the state).
  double exact_cg_tolerance{1e-12};
  /// CG iterations before giving up (then Cholesky); 0 = the state dimension n.
  int exact_cg_max_iterations{0};
  /// Spatial hash grid over landmark means (x, y) for association candidates: cell size (m) and the
  /// search radius (m) around the observation's back-projected position.
  double association_cell{2.0};
  double association_radius{3.0};
  /// Let the pipeline's active window archive landmarks (supports_archiving()): remove_landmarks()
  /// marginalizes them exactly out of (Ω, ξ) — the Schur complement onto their neighbours — and
  /// insert_landmark() brings one back from its mean and marginal
  /// covariance (its links are then lost). Off: every landmark stays in the filter (memory grows with
  /// the map on repeated routes, and so does the exact pose covariance's cost: two laps of office_loop
  /// took 1.3 s a frame). On by default (issue 18): the same map management as the covariance filters.
  bool archiving{true};
  /// Accept the pipeline's landmark random walk (add_landmark_noise: landmark_drift, the reinsertion
  /// inflation). Each call links the landmark's neighbours to each other (and to the pose). On by
  /// default (issue 18): the landmark drift is what makes the EKF consistent on the visual pipeline
  /// (two laps: pose ANEES 98 → 2.1), and the SEIF needs it as much. With archiving the fill-in stays
  /// bounded (two laps of office_loop: 72 ms a frame with the exact pose covariance); without
  /// archiving, 30 s of office_loop did not finish in 17 min. Off: the SEIF ignores the drift (then
  /// it no longer matches the EIF through the pipeline).
  bool landmark_noise{true};

  /// YAML keys: max_active, deactivation, sparsify, sparsification, relocation_landmarks, mean_recovery, recovery_block, recovery_batch, recovery_sweeps,
  /// refine, blanket_max, nis, pose_covariance, exact_map_covariance_max, exact_cg_min_dim,
  /// exact_cg_tolerance, exact_cg_max_iterations, association_cell, association_radius, archiving, landmark_noise. The common
  /// FilterOptions are the constructor's (load_filter_options, filter_factory.hpp).
  template <class V>
  void fields(V& v) {
    v("max_active", max_active, core::Range{1, 1e6});
    v("deactivation", deactivation, kDeactivationNames);
    v("sparsify", sparsify);
    v("sparsification", sparsification, kSparsificationNames);
    v("relocation_landmarks", relocation_landmarks, core::Range{2, 1e6});
    v("mean_recovery", mean_recovery, kMeanRecoveryNames);
    v("recovery_block", recovery_block, kRecoveryBlockNames);
    v("recovery_batch", recovery_batch, core::Range{0, 1e6});
    v("recovery_sweeps", recovery_sweeps, core::Range{0, 100});
    v("refine", refine, kRefineNames);
    v("blanket_max", blanket_max, core::Range{0, 1000});
    v("nis", nis);
    v("pose_covariance", pose_covariance, kPoseCovarianceNames);
    v("exact_map_covariance_max", exact_map_covariance_max, core::Range{0, 1e9});
    v("exact_cg_min_dim", exact_cg_min_dim, core::Range{0, 1e9});
    v("exact_cg_tolerance", exact_cg_tolerance, core::Range{0.0, 1.0, true, true});
    v("exact_cg_max_iterations", exact_cg_max_iterations, core::Range{0, 1e9});
    v("association_cell", association_cell, core::Range{0.0, 1e6, false, true});
    v("association_radius", association_radius, core::Range{0.0, 1e6});
    v("archiving", archiving);
    v("landmark_noise", landmark_noise);
  }
  void load(core::ConfigNode& n) { core::load_options(n, *this); }
  /// Throws core::ConfigError naming the key.
  void validate() const { core::check_options(*this, "seif"); }
};

/// Counters of the SEIF's sparse structure (diagnostics, benchmarks).
struct SeifStats {
  std::size_t landmarks{0};
  std::size_t active{0};
  std::size_t links{0};              ///< landmark–landmark blocks (pairs)
  std::size_t max_degree{0};         ///< most links of one landmark
  std::size_t memory_bytes{0};       ///< approximate heap held by Ω's storage
  std::uint64_t sparsifications{0};  ///< landmarks deactivated so far
  std::uint64_t relocations{0};      ///< ESEIF pose marginalizations + relocalizations (not checkpointed)
  // Exact recoveries of the means (recover_mean_exact(), landmarks()) since construction:
  std::uint64_t exact_cg{0};         ///< solved by conjugate gradients
  std::uint64_t exact_cg_failed{0};  ///< CG attempted but failed (then the Cholesky factorization ran)
  std::uint64_t exact_cholesky{0};   ///< solved by a sparse Cholesky factorization
  int exact_cg_last_iterations{0};   ///< iterations of the last CG solve
  double exact_cg_last_residual{0};  ///< its relative residual ‖ξ − Ω μ‖ / ‖ξ‖
};

class Seif final : public SlamFilter {
 public:
  /// Throws std::invalid_argument for a null model or an unsupported landmark dimension (2, 3, 6 are
  /// supported), core::ConfigError for invalid options.
  Seif(std::shared_ptr<const MeasurementModel> model, FilterOptions common = {}, SeifOptions options = {});
  ~Seif() override;
  Seif(const Seif&) = delete;
  Seif& operator=(const Seif&) = delete;

  std::string kind() const override { return "seif"; }
  void initialize(const core::Pose2& r0, const Eigen::Matrix3d& P0) override;
  void predict(const Control& u) override;
  UpdateReport update(const std::vector<Observation>& observations) override;
  core::Pose2 pose() const override;
  Eigen::Matrix3d pose_covariance() const override;
  std::size_t num_landmarks() const override;
  bool has_landmark(std::uint64_t id) const override;
  std::vector<std::uint64_t> landmark_ids() const override;
  /// The landmark's current (amortized) mean with its Markov-blanket marginal covariance.
  std::optional<LandmarkEstimate> landmark(std::uint64_t id) const override;
  /// The whole map from an exact recovery of μ (the filter's own amortized μ is left unchanged).
  std::vector<LandmarkEstimate> landmarks() const override;
  std::optional<Innovation> innovation(const Observation& obs, std::uint64_t id) const override;
  /// Ω's non-zero blocks as triplets, ξ, the filter's own μ, the active order and the round-robin
  /// cursor: restore() reproduces the filter bit for bit.
  FilterSnapshot snapshot() const override;
  /// Throws std::invalid_argument when the snapshot is not a SEIF snapshot of this model's dimensions
  /// or is inconsistent (pose links outside the active set, asymmetric structure, ...).
  void restore(const FilterSnapshot& snapshot) override;
  const MeasurementModel& model() const override { return *model_; }
  /// Archiving (SeifOptions::archiving): each landmark b is marginalized out exactly,
  /// Ω_NN −= Ω_Nb Ω_bb⁻¹ Ω_bN and ξ_N −= Ω_Nb Ω_bb⁻¹ ξ_b over its neighbours N (the pose among them
  /// when b is active: its landmark neighbours then become active, and the next update's
  /// sparsification restores max_active), so the posterior of the rest — and its means — are unchanged.
  /// O(Σ degree²) + one O(nnz) renumbering per call. Returns the number removed (0 when off).
  std::size_t remove_landmarks(const std::vector<std::uint64_t>& ids) override;
  /// A landmark back from the archive: Ω_ii = Σ⁻¹, ξ_i = Σ⁻¹ μ, no links (independent of the rest).
  bool insert_landmark(const LandmarkEstimate& landmark) override;
  bool supports_archiving() const override { return opt_.archiving; }
  /// The landmark random walk in information form: the landmark b is replaced by b' = b + w,
  /// w ~ N(0, Q), and b marginalized out. With G = (I + Q Ω_bb)⁻¹ (no Q⁻¹ needed):
  ///   Ω_xx' = Ω_xx − Ω_xb G Q Ω_bx,  ξ_x' = ξ_x − Ω_xb G Q ξ_b  over b's neighbours x (pose included),
  ///   Ω_xb' = Ω_xb G,  Ω_bb' = Ω_bb G,  ξ_b' = Gᵀ ξ_b;  the means are unchanged.
  /// b's neighbours become linked to each other (and to the pose when b is active: they become active,
  /// and the step's sparsification brings the active set back). O(degree²).
  bool add_landmark_noise(std::uint64_t id, const MatX6& Q) override;

  // ---- SEIF specifics (the step functions of §5.4 are public for tests and tools) ----
  /// Replaces the filter's μ by the exact μ = Ω⁻¹ ξ (conjugate gradients or sparse Cholesky:
  /// exact_cg_min_dim). False when Ω is not PD (μ unchanged).
  bool recover_mean_exact();
  /// One amortized recovery pass: the pose and the active landmarks (jointly, or `sweeps` coordinate
  /// sweeps, per recovery_block), then the next `batch` landmarks of the round-robin (coordinate
  /// descent, PR table 12.5).
  void recover_mean_amortized(int sweeps, int batch);
  /// μ of the pose and the active landmarks = the exact solution of their rows of Ω μ = ξ with the
  /// passive landmarks held at their current means. O((3 + A·d)³).
  void recover_active_joint();
  /// One measurement update (or initialization) with one observation, without recovery/sparsification.
  /// Returns the landmark id used (0: rejected).
  std::uint64_t observe(const Observation& obs);
  /// Sparsification (PR table 12.4) deactivating exactly these active landmarks.
  void sparsify(const std::vector<std::uint64_t>& deactivate);
  std::vector<std::uint64_t> active_ids() const;
  /// Ω (both triangles), ξ and the filter's μ in state order.
  Eigen::SparseMatrix<double> information_matrix() const;
  Eigen::VectorXd information_vector() const;
  Eigen::VectorXd mean_vector() const;
  SeifStats stats() const;
  const SeifOptions& options() const { return opt_; }
  const FilterOptions& common_options() const { return common_; }

  struct Impl;  // the block-size-templated implementation (src/seif_impl.hpp)

 private:
  FilterOptions common_;
  SeifOptions opt_;
  std::shared_ptr<const MeasurementModel> model_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace dvslam::estimation
