#include "dvslam/estimation/seif.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/SparseCholesky>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <tuple>
#include <unordered_map>

#include "dvslam/estimation/block_sparse.hpp"
#include "dvslam/estimation/chi2.hpp"
#include "dvslam/estimation/eif.hpp"
#include "information_common.hpp"

namespace dvslam::estimation {

// ---------------------------------------------------------------------------------------------------
// Options
// ---------------------------------------------------------------------------------------------------
void SeifOptions::load(core::ConfigNode& n) {
  n.get("max_active", max_active, core::Range{1, 1e6});
  n.get("sparsify", sparsify);
  n.get("sparsification", sparsification, {"pr", "eseif"});
  n.get("relocation_landmarks", relocation_landmarks, core::Range{2, 1e6});
  n.get("mean_recovery", mean_recovery, {"amortized", "exact"});
  n.get("recovery_batch", recovery_batch, core::Range{0, 1e6});
  n.get("recovery_block", recovery_block, {"joint", "coordinate"});
  n.get("recovery_sweeps", recovery_sweeps, core::Range{0, 100});
  n.get("refine", refine, {"none", "coordinate", "joint"});
  n.get("deactivation", deactivation, {"recency", "weakest"});
  n.get("blanket_max", blanket_max, core::Range{0, 1000});
  n.get("nis", nis);
  n.get("pose_covariance", pose_covariance, {"exact", "blanket"});
  n.get("exact_map_covariance_max", exact_map_covariance_max, core::Range{0, 1e9});
  n.get("exact_cg_min_dim", exact_cg_min_dim, core::Range{0, 1e9});
  n.get("exact_cg_tolerance", exact_cg_tolerance, core::Range{0.0, 1.0, true, true});
  n.get("exact_cg_max_iterations", exact_cg_max_iterations, core::Range{0, 1e9});
  n.get("association_cell", association_cell, core::Range{0.0, 1e6, false, true});
  n.get("association_radius", association_radius, core::Range{0.0, 1e6});
  n.get("archiving", archiving);
  n.get("landmark_noise", landmark_noise);
}

void SeifOptions::validate() const {
  validate_filter_options(filter, "seif");
  core::config_check(max_active >= 1, "seif", "max_active", "must be >= 1");
  core::config_check(sparsification == "pr" || sparsification == "eseif", "seif", "sparsification",
                     "must be 'pr' or 'eseif'");
  core::config_check(relocation_landmarks >= 2, "seif", "relocation_landmarks", "must be >= 2");
  core::config_check(mean_recovery == "amortized" || mean_recovery == "exact", "seif", "mean_recovery",
                     "must be 'amortized' or 'exact'");
  core::config_check(recovery_batch >= 0, "seif", "recovery_batch", "must be >= 0");
  core::config_check(recovery_sweeps >= 0, "seif", "recovery_sweeps", "must be >= 0");
  core::config_check(recovery_block == "joint" || recovery_block == "coordinate", "seif", "recovery_block",
                     "must be 'joint' or 'coordinate'");
  core::config_check(deactivation == "recency" || deactivation == "weakest", "seif", "deactivation",
                     "must be 'recency' or 'weakest'");
  core::config_check(refine == "none" || refine == "coordinate" || refine == "joint", "seif", "refine",
                     "must be 'none', 'coordinate' or 'joint'");
  core::config_check(blanket_max >= 0, "seif", "blanket_max", "must be >= 0");
  core::config_check(pose_covariance == "exact" || pose_covariance == "blanket", "seif", "pose_covariance",
                     "must be 'exact' or 'blanket'");
  core::config_check(exact_map_covariance_max >= 0, "seif", "exact_map_covariance_max", "must be >= 0");
  core::config_check(exact_cg_min_dim >= 0, "seif", "exact_cg_min_dim", "must be >= 0");
  core::config_check(exact_cg_tolerance > 0.0 && exact_cg_tolerance < 1.0, "seif", "exact_cg_tolerance",
                     "must be in (0, 1)");
  core::config_check(exact_cg_max_iterations >= 0, "seif", "exact_cg_max_iterations", "must be >= 0");
  core::config_check(association_cell > 0.0 && std::isfinite(association_cell), "seif", "association_cell",
                     "must be > 0");
  core::config_check(association_radius >= 0.0 && std::isfinite(association_radius), "seif", "association_radius",
                     "must be >= 0");
}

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

namespace {

constexpr std::uint32_t kNone = std::numeric_limits<std::uint32_t>::max();
constexpr int kSnapshotFormat = 1;
constexpr std::size_t kExtraHeader = 7;  // format, D, cursor, step, sparsifications, auto-id offset, N

using SparseLLT = Eigen::SimplicialLLT<Eigen::SparseMatrix<double>, Eigen::Lower, Eigen::AMDOrdering<int>>;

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

  SeifCore(const SeifOptions& opt, const MeasurementModel& model)
      : opt_(opt),
        model_(model),
        motion_(opt.filter.motion),
        gate_(chi2_quantile(opt.filter.association_gate_probability, model.z_dim())),
        exact_(opt.mean_recovery == "exact"),
        joint_(opt.recovery_block == "joint"),
        eseif_(opt.sparsification == "eseif"),
        refine_(opt.refine == "joint"        ? Refine::kJoint
                : opt.refine == "coordinate" ? Refine::kCoordinate
                                             : Refine::kNone) {
    initialize(core::Pose2{}, Eigen::Matrix3d::Identity() * 1e-6);
  }

  // ---- lifecycle ----
  void initialize(const core::Pose2& r0, const Eigen::Matrix3d& P0) override {
    Eigen::Matrix3d Om;
    if (!detail::invert_spd(Eigen::Matrix3d(0.5 * (P0 + P0.transpose())), Om))
      throw std::invalid_argument("Seif::initialize: P0 is not symmetric positive definite");
    info_.clear();
    info_.pose() = Om;
    mu_r_ = r0.vector();
    mu_r_(2) = core::wrap_angle(mu_r_(2));
    xi_r_ = Om * mu_r_;
    mu_.clear();
    xi_.clear();
    meta_.clear();
    index_.clear();
    grid_.clear();
    scratch_pos_.clear();
    next_auto_id_ = opt_.filter.auto_id_base;
    step_ = 0;
    cursor_ = 0;
    sparsifications_ = 0;
    touch();
  }

  // ---- motion update (§5.4, PR table 12.2): O(A²) ----
  void predict(const Control& u) override {
    if (!(u.dt > 0.0) || !std::isfinite(u.v) || !std::isfinite(u.w) || !std::isfinite(u.vy) || !(u.var_vy >= 0.0) || !u.M.allFinite()) return;
    Eigen::Matrix3d F_r;
    Eigen::Matrix<double, 3, 2> F_u;
    const core::Pose2 r1 = motion_.predict(pose(), u, &F_r, &F_u);
    const Eigen::Matrix3d Q = motion_.process_noise(F_u, u, pose().theta);
    // f(μ_r) on the same branch of θ as μ_r (the wrap is applied to μ and ξ together below).
    Eigen::Vector3d f = r1.vector();
    f(2) = mu_r_(2) + core::wrap_angle(r1.theta - mu_r_(2));
    const Eigen::Vector3d b = f - F_r * mu_r_;  // r' = F_r r + b (the linearized motion)
    const Eigen::Matrix3d A = F_r.inverse();    // I + Ψ restricted to the pose block
    const std::size_t na = info_.num_pose_links();

    // Φ = (I+Ψ)ᵀ Ω (I+Ψ): only Φ_rr and Φ_ri (i active) differ from Ω.
    const Eigen::Matrix3d Phi_rr = A.transpose() * info_.pose() * A;
    phi_.resize(na);
    for (std::size_t s = 0; s < na; ++s) phi_[s] = A.transpose() * info_.pose_link(s);
    // W = (Q⁻¹ + F_x Φ F_xᵀ)⁻¹ — Q⁻¹ here, not R⁻¹ (§5.4 pitfall); κ = Φ F_xᵀ W F_x Φ.
    const Eigen::Matrix3d W = detail::motion_gain(Q, Phi_rr);

    // ξ̄ = Ω̄ G μ* + Ω̄ F_xᵀ b, with Ω̄ G Ω⁻¹ = (I − Φ F_xᵀ W F_x)(I + Ψ)ᵀ: this uses ξ itself (not the
    // approximate μ of the landmarks), so the motion update is exact for the linearized model. With an
    // exact μ it equals PR's ξ + (λ − κ) μ + Ω̄ F_xᵀ δ.
    const Eigen::Vector3d xr1 = A.transpose() * xi_r_;
    const Eigen::Vector3d w = W * xr1;
    xi_r_ = xr1 - Phi_rr * w;
    for (std::size_t s = 0; s < na; ++s) xi_[info_.pose_link_landmark(s)].noalias() -= phi_[s].transpose() * w;

    // Ω̄ = Φ − κ over the pose and the active landmarks.
    const Eigen::Matrix3d Om_rr = Phi_rr - Phi_rr * W * Phi_rr;
    info_.pose() = 0.5 * (Om_rr + Om_rr.transpose());
    wphi_.resize(na);
    for (std::size_t s = 0; s < na; ++s) wphi_[s] = W * phi_[s];
    for (std::size_t s = 0; s < na; ++s) {
      const std::uint32_t i = info_.pose_link_landmark(s);
      const MatD Kii = phi_[s].transpose() * wphi_[s];
      MatD& Dii = info_.diag(i);
      Dii -= 0.5 * (Kii + Kii.transpose());
      for (std::size_t t = s + 1; t < na; ++t)
        info_.add_link(i, info_.pose_link_landmark(t), -(phi_[s].transpose() * wphi_[t]));
      info_.pose_link(s) = phi_[s] - Phi_rr * wphi_[s];
    }
    // + Ω̄ F_xᵀ b.
    xi_r_.noalias() += info_.pose() * b;
    for (std::size_t s = 0; s < na; ++s)
      xi_[info_.pose_link_landmark(s)].noalias() += info_.pose_link(s).transpose() * b;
    mu_r_ = f;
    wrap_heading();
    touch();
  }

  // ---- one time step of observations ----
  UpdateReport update(const std::vector<Observation>& observations) override {
    UpdateReport rep;
    rep.associated_ids.assign(observations.size(), 0);
    ++step_;
    if (!exact_) recover_mean_amortized(opt_.recovery_sweeps, opt_.recovery_batch);
    // Id-less observations are associated against the map before this frame's updates (like the
    // covariance filters), then everything is processed sequentially.
    const std::vector<Assigned> assigned = associate_frame(observations);
    // ESEIF: the observations held out of this step's updates to relocalize the pose (none: no
    // sparsification this step).
    const std::vector<std::size_t> held =
        opt_.sparsify && eseif_ ? relocation_candidates(observations, assigned) : std::vector<std::size_t>{};
    for (std::size_t k = 0; k < observations.size(); ++k)
      if (std::find(held.begin(), held.end(), k) == held.end())
        rep.associated_ids[k] = observe_impl(observations[k], assigned[k], &rep);
    if (!held.empty()) {
      relocate(observations, assigned, held, &rep);
    } else if (opt_.sparsify && !eseif_ && info_.num_pose_links() > static_cast<std::size_t>(opt_.max_active)) {
      sparsify_pr();
    }
    touch();
    return rep;
  }

  /// PR table 12.4 on the landmarks beyond max_active.
  void sparsify_pr() {
    // Which active landmarks to deactivate: by default the least recently observed, and among those
    // last observed in the same step (e.g. more landmarks in view than A) the most weakly linked to
    // the pose: the normalized link ‖L_r⁻¹ Ω_ri L_i⁻ᵀ‖_F² (Ω_rr = L_r L_rᵀ, Ω_ii = L_i L_iᵀ; the squared
    // partial correlation of pose and landmark), whose removal discards the least information.
    const std::size_t na = info_.num_pose_links();
    const Eigen::LLT<Eigen::Matrix3d> Lr(info_.pose());
    strength_.resize(na);
    for (std::size_t t = 0; t < na; ++t) {
      const Eigen::LLT<MatD> Li(info_.diag(info_.pose_link_landmark(t)));
      const Mat3D C = Lr.matrixL().solve(info_.pose_link(t));
      strength_[t] = Eigen::Matrix<double, D, 3>(Li.matrixL().solve(C.transpose())).squaredNorm();
    }
    order_.resize(na);
    std::iota(order_.begin(), order_.end(), 0u);
    const bool weakest_only = opt_.deactivation == "weakest";
    std::stable_sort(order_.begin(), order_.end(), [&](std::uint32_t a, std::uint32_t b) {
      const auto la = meta_[info_.pose_link_landmark(a)].last_seen, lb = meta_[info_.pose_link_landmark(b)].last_seen;
      if (weakest_only || la == lb) return strength_[a] < strength_[b];
      return la < lb;
    });
    std::vector<std::uint32_t> m0;
    m0.reserve(na - static_cast<std::size_t>(opt_.max_active));
    for (std::size_t k = 0; k < na - static_cast<std::size_t>(opt_.max_active); ++k)
      m0.push_back(info_.pose_link_landmark(order_[k]));
    sparsify_indices(m0);
  }

  // ---- ESEIF sparsification (Walter, Eustice, Leonard 2007) ----
  /// The observations to hold out for a relocalization when this step would leave more than max_active
  /// landmarks active: up to relocation_landmarks observations of distinct landmarks already in the
  /// map, the most often observed first. Empty (no sparsification) below the bound or with fewer than 2.
  std::vector<std::size_t> relocation_candidates(const std::vector<Observation>& observations,
                                                 const std::vector<Assigned>& assigned) const {
    std::size_t active = info_.num_pose_links();
    std::vector<std::uint32_t> seen;
    std::vector<std::pair<std::size_t, std::size_t>> cand;  // (−observations, k) of distinct known landmarks
    for (std::size_t k = 0; k < observations.size(); ++k) {
      if (!detail::observation_ok(observations[k], model_.z_dim())) continue;
      const std::uint32_t i = assigned[k].index;
      if (i == kNone) {
        ++active;  // a new landmark starts active
        continue;
      }
      if (std::find(seen.begin(), seen.end(), i) != seen.end()) continue;
      seen.push_back(i);
      if (!info_.linked_to_pose(i)) ++active;
      cand.emplace_back(std::numeric_limits<std::size_t>::max() - meta_[i].observations, k);
    }
    if (active <= static_cast<std::size_t>(opt_.max_active) || cand.size() < 2) return {};
    std::sort(cand.begin(), cand.end());
    std::vector<std::size_t> held;
    const auto cap = static_cast<std::size_t>(std::min(opt_.relocation_landmarks, opt_.max_active));
    for (std::size_t c = 0; c < cand.size() && held.size() < cap; ++c)
      held.push_back(cand[c].second);
    return held;
  }

  /// The held-out observations: gated (as observe_impl), then — if together they determine the pose —
  /// the pose is marginalized out and put back from them alone; otherwise they update the filter as usual.
  void relocate(const std::vector<Observation>& observations, const std::vector<Assigned>& assigned,
                const std::vector<std::size_t>& held, UpdateReport* rep) {
    struct Use {
      std::size_t k;
      std::uint32_t i;
      double d2;
      MatX3 H_r;
      MatX6 H_m;
      VecX6 e;
    };
    std::vector<Use> use;
    Eigen::Matrix3d Jr = Eigen::Matrix3d::Zero();  // Σ H_rᵀ R⁻¹ H_r: the relocalized pose's information
    for (std::size_t k : held) {
      const Observation& obs = observations[k];
      Use u{k, assigned[k].index, assigned[k].mahalanobis2, {}, {}, {}};
      if (!info_.linked_to_pose(u.i) && !exact_) cd_landmark(u.i);
      MatX6 Rinv;
      if (!linearize(obs, u.i, &u.H_r, &u.H_m, &u.e) || !detail::invert_spd(obs.R, Rinv)) {
        ++rep->rejected;
        continue;
      }
      if (obs.landmark_id != 0 && (opt_.nis || opt_.filter.gate_known_ids)) {
        const auto inn = innovation_from(obs, u.i, u.H_r, u.H_m, u.e);
        if (!inn || (opt_.filter.gate_known_ids && inn->mahalanobis2 >= gate_)) {
          ++rep->rejected;
          continue;
        }
        u.d2 = inn->mahalanobis2;
      }
      Jr += u.H_r.transpose() * Rinv * u.H_r;
      use.push_back(std::move(u));
    }
    // Does the relocalization determine the pose? (relative to the information it replaces)
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(0.5 * (Jr + Jr.transpose()), Eigen::EigenvaluesOnly);
    const bool determined = use.size() >= 2 && es.eigenvalues()(0) > 1e-9 * std::max(1.0, es.eigenvalues()(2));
    if (!determined || !marginalize_pose()) {
      for (const Use& u : use) rep->associated_ids[u.k] = observe_impl(observations[u.k], assigned[u.k], rep);
      return;
    }
    for (const Use& u : use) {
      information_update(observations[u.k], u.i, u.H_r, u.H_m, u.e);
      ++meta_[u.i].observations;
      meta_[u.i].last_seen = step_;
      ++rep->updates;
      if (std::isfinite(u.d2)) rep->nis_sum += u.d2;
      rep->associated_ids[u.k] = meta_[u.i].id;
    }
    ++relocations_;
    if (exact_) {
      recover_mean_exact();
    } else {
      solve_active_joint();
    }
  }

  /// Marginalizes the pose out of (Ω, ξ) exactly: Ω_aa' −= Ω_ar Ω_rr⁻¹ Ω_ra', ξ_a −= Ω_ar Ω_rr⁻¹ ξ_r over
  /// the active landmarks a, a' (the Schur complement; they become linked to each other), then the pose
  /// has no information and no links (its mean μ_r stays the linearization point). False when Ω_rr is
  /// not PD (nothing changed).
  bool marginalize_pose() {
    const Eigen::LLT<Eigen::Matrix3d> llt(info_.pose());
    if (llt.info() != Eigen::Success) return false;
    const Eigen::Matrix3d Rinv = llt.solve(Eigen::Matrix3d::Identity());
    const Eigen::Vector3d g = Rinv * xi_r_;
    const std::size_t na = info_.num_pose_links();
    jset_.resize(na);
    phi_.resize(na);
    for (std::size_t s = 0; s < na; ++s) {
      jset_[s] = info_.pose_link_landmark(s);
      phi_[s] = info_.pose_link(s);
    }
    for (std::size_t s = 0; s < na; ++s) {
      const std::uint32_t i = jset_[s];
      const Eigen::Matrix<double, D, 3> T = phi_[s].transpose() * Rinv;
      const MatD Dii = T * phi_[s];
      info_.diag(i) -= 0.5 * (Dii + Dii.transpose());
      xi_[i].noalias() -= phi_[s].transpose() * g;
      for (std::size_t t = s + 1; t < na; ++t) info_.add_link(i, jset_[t], -(T * phi_[t]));
    }
    for (std::uint32_t i : jset_) info_.unlink_pose(i);
    info_.pose().setZero();
    xi_r_.setZero();
    sparsifications_ += na;
    return true;
  }

  std::uint64_t observe(const Observation& obs) override {
    UpdateReport rep;
    const std::vector<Assigned> a = associate_frame({obs});
    const std::uint64_t id = observe_impl(obs, a[0], &rep);
    touch();
    return id;
  }

  // ---- mean recovery ----
  void recover_mean_amortized(int sweeps, int batch) override {
    if (joint_) {
      solve_active_joint();
    } else {
      for (int s = 0; s < sweeps; ++s) {
        cd_pose();
        for (std::size_t t = 0; t < info_.num_pose_links(); ++t) cd_landmark(info_.pose_link_landmark(t));
      }
    }
    const std::size_t n = mu_.size();
    for (int b = 0; b < batch && n > 0; ++b) {
      if (cursor_ >= n) cursor_ = 0;
      const auto i = static_cast<std::uint32_t>(cursor_++);
      if (!info_.linked_to_pose(i)) cd_landmark(i);
    }
    if (cursor_ >= n) cursor_ = 0;
    touch();
  }

  void recover_active_joint() override {
    solve_active_joint();
    touch();
  }

  bool recover_mean_exact() override {
    Eigen::VectorXd x;
    if (!solve_exact(&x)) return false;
    mu_r_ = x.head<3>();
    for (std::size_t i = 0; i < mu_.size(); ++i) {
      mu_[i] = x.segment<D>(static_cast<Eigen::Index>(Info::offset(static_cast<std::uint32_t>(i))));
      regrid(static_cast<std::uint32_t>(i));
    }
    wrap_heading();
    touch();
    return true;
  }

  // ---- sparsification (§5.4, PR table 12.4) ----
  void sparsify(const std::vector<std::uint64_t>& ids) override {
    std::vector<std::uint32_t> m0;
    for (std::uint64_t id : ids) {
      const auto it = index_.find(id);
      if (it == index_.end() || !info_.linked_to_pose(it->second)) continue;
      if (std::find(m0.begin(), m0.end(), it->second) == m0.end()) m0.push_back(it->second);
    }
    if (!m0.empty()) sparsify_indices(m0);
    touch();
  }

  // ---- archiving (the pipeline's active window) ----
  /// nbr_ / nbr_blocks_ := b's landmark neighbours (those not `gone`) and Ω_{j,b} = Ω_{b,j}ᵀ (copied:
  /// add_link grows the rows they come from).
  void gather_neighbours(std::uint32_t b, const std::vector<bool>* gone) {
    nbr_.clear();
    nbr_blocks_.clear();
    for (std::size_t k = 0; k < info_.degree(b); ++k) {
      const std::uint32_t j = info_.neighbor(b, k);
      if (gone && (*gone)[j]) continue;
      nbr_.push_back(j);
      nbr_blocks_.push_back(info_.link(b, k).transpose());
    }
  }

  /// The Schur update of b's neighbourhood (nbr_ and, if active, the pose) for marginalizing b with
  /// K (Ω_bb⁻¹: removal; (Ω_bb + Q⁻¹)⁻¹: its random walk): Ω_ac −= Ω_ab K Ω_bc, ξ_a −= Ω_ab K ξ_b over
  /// every pair of them (the neighbours become linked to each other and to the pose). b's own blocks
  /// are the caller's.
  void schur_onto_neighbours(std::uint32_t b, const MatD& K, const VecD& Kxi) {
    for (std::size_t a = 0; a < nbr_.size(); ++a) {
      const MatD T = nbr_blocks_[a] * K;  // Ω_ab K
      const MatD Daa = T * nbr_blocks_[a].transpose();
      info_.diag(nbr_[a]) -= 0.5 * (Daa + Daa.transpose());
      xi_[nbr_[a]].noalias() -= nbr_blocks_[a] * Kxi;
      for (std::size_t c = a + 1; c < nbr_.size(); ++c) info_.add_link(nbr_[a], nbr_[c], -(T * nbr_blocks_[c].transpose()));
    }
    if (!info_.linked_to_pose(b)) return;
    const Mat3D Orb = info_.pose_link(info_.pose_slot(b));
    const Mat3D T = Orb * K;
    const Eigen::Matrix3d Drr = T * Orb.transpose();
    info_.pose() -= 0.5 * (Drr + Drr.transpose());
    xi_r_.noalias() -= Orb * Kxi;
    for (std::size_t a = 0; a < nbr_.size(); ++a) info_.pose_link(info_.link_pose(nbr_[a])) -= T * nbr_blocks_[a].transpose();
  }

  std::size_t remove_landmarks(const std::vector<std::uint64_t>& ids) override {
    std::vector<std::uint32_t> out;
    for (std::uint64_t id : ids) {
      const auto it = index_.find(id);
      if (it != index_.end() && std::find(out.begin(), out.end(), it->second) == out.end()) out.push_back(it->second);
    }
    if (out.empty()) return 0;
    std::vector<bool> gone(mu_.size(), false);
    std::size_t removed = 0;
    for (std::uint32_t b : out) {
      const Eigen::LLT<MatD> llt(info_.diag(b));
      if (llt.info() != Eigen::Success) continue;  // Ω not PD there (never expected): kept
      const MatD Binv = llt.solve(MatD::Identity());
      // An active landmark: the pose is one more neighbour. Its neighbours become linked to the pose
      // (active); the next update's sparsification brings the active set back to max_active.
      gather_neighbours(b, &gone);
      schur_onto_neighbours(b, Binv, Binv * xi_[b]);
      if (info_.linked_to_pose(b)) info_.unlink_pose(b);
      gone[b] = true;
      ++removed;
    }
    if (removed == 0) return 0;
    const std::vector<std::uint32_t> to = info_.remove_landmarks(gone);
    std::size_t n = 0, cursor = 0;
    for (std::uint32_t i = 0; i < to.size(); ++i) {
      if (to[i] == kNone) {
        index_.erase(meta_[i].id);
        continue;
      }
      if (i < cursor_) ++cursor;
      mu_[n] = mu_[i];
      xi_[n] = xi_[i];
      meta_[n] = meta_[i];
      index_[meta_[n].id] = static_cast<std::uint32_t>(n);
      ++n;
    }
    mu_.resize(n);
    xi_.resize(n);
    meta_.resize(n);
    cursor_ = cursor >= n ? 0 : cursor;
    rebuild_scratch_and_grid();
    touch();
    return removed;
  }

  bool insert_landmark(const LandmarkEstimate& est) override {
    if (est.id == 0 || index_.count(est.id) || est.kind != model_.landmark_kind() || est.mean.size() != D ||
        est.covariance.rows() < D || est.covariance.cols() < D || !est.mean.allFinite())
      return false;
    const MatD P = est.covariance.topLeftCorner(D, D);
    MatD Om;
    if (!P.allFinite() || !detail::invert_spd(MatD(0.5 * (P + P.transpose())), Om)) return false;
    const VecD m = est.mean.head(D);
    const std::uint32_t i = info_.add_landmark();
    info_.diag(i) = Om;
    xi_.push_back(Om * m);
    mu_.push_back(m);
    Meta meta;
    meta.id = est.id;
    meta.observations = est.observations;
    meta.last_seen = step_;
    meta_.push_back(meta);
    index_[est.id] = i;
    scratch_pos_.push_back(kNone);
    regrid(i);
    touch();
    return true;
  }

  bool add_landmark_noise(std::uint64_t id, const MatX6& Qin) override {
    const auto it = index_.find(id);
    if (it == index_.end() || Qin.rows() != D || Qin.cols() != D || !Qin.allFinite()) return false;
    const std::uint32_t b = it->second;
    const MatD Q = 0.5 * (MatD(Qin) + MatD(Qin).transpose());
    const Eigen::PartialPivLU<MatD> lu(MatD::Identity() + Q * info_.diag(b));
    const MatD G = lu.inverse();
    if (!G.allFinite()) return false;
    const MatD F = 0.5 * (G * Q + (G * Q).transpose());  // G Q = (Ω_bb + Q⁻¹)⁻¹, symmetric
    // The neighbours' part is the Schur update of marginalizing b with K = F = (Ω_bb + Q⁻¹)⁻¹; b's own
    // links scale: Ω_ab' = Ω_ab G (the (b, a) block becomes Gᵀ Ω_ba), Ω_rb' = Ω_rb G.
    gather_neighbours(b, nullptr);
    schur_onto_neighbours(b, F, F * xi_[b]);
    for (std::size_t a = 0; a < nbr_.size(); ++a)
      info_.add_link(b, nbr_[a], (G.transpose() - MatD::Identity()) * nbr_blocks_[a].transpose());
    if (info_.linked_to_pose(b)) info_.pose_link(info_.pose_slot(b)) = info_.pose_link(info_.pose_slot(b)) * G;
    const MatD Dbb = info_.diag(b) * G;
    info_.diag(b) = 0.5 * (Dbb + Dbb.transpose());
    xi_[b] = G.transpose() * xi_[b];
    touch();
    return true;
  }

  // ---- queries ----
  core::Pose2 pose() const override { return {mu_r_(0), mu_r_(1), mu_r_(2)}; }

  Eigen::Matrix3d pose_covariance() const override {
    if (cov_version_ == version_) return pose_cov_cache_;
    Eigen::Matrix3d P;
    if (opt_.pose_covariance == "exact") {
      const Eigen::SparseMatrix<double> S = info_.to_sparse_lower();
      SparseLLT llt(S);
      Eigen::MatrixXd E = Eigen::MatrixXd::Zero(S.rows(), 3);
      E.topRows(3).setIdentity();
      if (llt.info() == Eigen::Success) {
        P = Eigen::MatrixXd(llt.solve(E)).topRows(3);
      } else {
        P = info_.pose().inverse();  // not PD (never expected): the pose's conditional covariance
      }
    } else {
      blanket_.clear();
      for (std::size_t s = 0; s < info_.num_pose_links(); ++s) blanket_.push_back(info_.pose_link_landmark(s));
      const Eigen::MatrixXd M = gather(blanket_);
      Eigen::LLT<Eigen::MatrixXd> llt(M);
      Eigen::MatrixXd E = Eigen::MatrixXd::Zero(M.rows(), 3);
      E.topRows(3).setIdentity();
      P = Eigen::MatrixXd(llt.solve(E)).topRows(3);
    }
    pose_cov_cache_ = 0.5 * (P + P.transpose());
    cov_version_ = version_;
    return pose_cov_cache_;
  }

  std::size_t num_landmarks() const override { return mu_.size(); }
  bool has_landmark(std::uint64_t id) const override { return index_.count(id) != 0; }
  std::vector<std::uint64_t> landmark_ids() const override {
    std::vector<std::uint64_t> ids;
    ids.reserve(meta_.size());
    for (const auto& m : meta_) ids.push_back(m.id);
    return ids;
  }

  std::optional<LandmarkEstimate> landmark(std::uint64_t id) const override {
    const auto it = index_.find(id);
    if (it == index_.end()) return std::nullopt;
    const std::uint32_t i = it->second;
    LandmarkEstimate e = estimate_base(i);
    e.mean = mu_[i];
    e.covariance = blanket_joint(i).template bottomRightCorner<D, D>();
    return e;
  }

  std::vector<LandmarkEstimate> landmarks() const override {
    std::vector<LandmarkEstimate> out;
    if (mu_.empty()) return out;
    // Exact covariances need the factorization anyway; the means alone come from CG on a large state.
    const bool want_cov = mu_.size() <= static_cast<std::size_t>(opt_.exact_map_covariance_max);
    const Eigen::VectorXd b = full_xi();
    Eigen::VectorXd x;
    bool ok = !want_cov && solve_cg(b, &x);
    Eigen::SparseMatrix<double> S;
    SparseLLT llt;
    bool factored = false;
    if (!ok) {
      S = info_.to_sparse_lower();
      llt.compute(S);
      ++exact_cholesky_;
      factored = ok = llt.info() == Eigen::Success;
      if (ok) x = llt.solve(b);
    }
    const bool exact_cov = factored && want_cov;
    out.reserve(mu_.size());
    Eigen::MatrixXd E;
    for (std::uint32_t i = 0; i < mu_.size(); ++i) {
      LandmarkEstimate e = estimate_base(i);
      const auto o = static_cast<Eigen::Index>(Info::offset(i));
      e.mean = ok ? VecX6(x.segment<D>(o)) : VecX6(mu_[i]);
      if (exact_cov) {
        E = Eigen::MatrixXd::Zero(S.rows(), D);
        E.middleRows(o, D).setIdentity();
        const Eigen::MatrixXd X = llt.solve(E);
        const MatD C = X.middleRows(o, D);
        e.covariance = 0.5 * (C + C.transpose());
      } else {
        e.covariance = blanket_joint(i).template bottomRightCorner<D, D>();
      }
      out.push_back(std::move(e));
    }
    return out;
  }

  std::optional<Innovation> innovation(const Observation& obs, std::uint64_t id) const override {
    const auto it = index_.find(id);
    if (it == index_.end() || !detail::observation_ok(obs, model_.z_dim())) return std::nullopt;
    MatX3 H_r;
    MatX6 H_m;
    VecX6 e;
    if (!linearize(obs, it->second, &H_r, &H_m, &e)) return std::nullopt;
    return innovation_from(obs, it->second, H_r, H_m, e);
  }

  // ---- snapshots ----
  FilterSnapshot snapshot() const override {
    FilterSnapshot s;
    s.filter = "seif";
    s.mean = mean_vector();
    s.xi = full_xi();
    s.sparse_triplets = info_.triplets();
    s.landmarks.reserve(meta_.size());
    for (std::uint32_t i = 0; i < meta_.size(); ++i) {
      FilterSnapshot::Slot sl;
      sl.id = meta_[i].id;
      sl.kind = model_.landmark_kind();
      sl.observations = meta_[i].observations;
      sl.active = info_.linked_to_pose(i);
      s.landmarks.push_back(sl);
    }
    s.extra = {static_cast<double>(kSnapshotFormat),  static_cast<double>(D),
               static_cast<double>(cursor_),          static_cast<double>(step_),
               static_cast<double>(sparsifications_), static_cast<double>(next_auto_id_ - opt_.filter.auto_id_base),
               static_cast<double>(meta_.size())};
    for (const auto& m : meta_) s.extra.push_back(static_cast<double>(m.last_seen));
    return s;
  }

  void restore(const FilterSnapshot& s) override {
    auto fail = [](const std::string& why) { throw std::invalid_argument("Seif::restore: " + why); };
    if (s.filter != "seif") fail("snapshot of filter '" + s.filter + "'");
    const std::size_t N = s.landmarks.size();
    const auto n = static_cast<Eigen::Index>(3 + D * N);
    if (s.mean.size() != n || s.xi.size() != n) fail("mean/xi size does not match " + std::to_string(N) + " landmarks");
    if (s.dense.size() != 0) fail("a SEIF snapshot carries sparse triplets, not a dense matrix");
    if (s.extra.size() != kExtraHeader + N || s.extra[0] != kSnapshotFormat || s.extra[1] != D ||
        s.extra[6] != static_cast<double>(N))
      fail("missing or unknown SEIF extra data (format/dimension)");
    if (!s.mean.allFinite() || !s.xi.allFinite()) fail("non-finite mean or information vector");
    for (const auto& t : s.sparse_triplets)
      if (!std::isfinite(t.value())) fail("non-finite information matrix entry");
    Info info;
    if (!info.from_triplets(N, s.sparse_triplets)) fail("information matrix triplets outside the state or asymmetric");
    std::unordered_map<std::uint64_t, std::uint32_t> index;
    std::vector<Meta> meta(N);
    for (std::uint32_t i = 0; i < N; ++i) {
      const auto& sl = s.landmarks[i];
      if (sl.kind != model_.landmark_kind()) fail("landmark kind does not match the measurement model");
      if (sl.id == 0 || !index.emplace(sl.id, i).second) fail("zero or duplicate landmark id " + std::to_string(sl.id));
      if (sl.active != info.linked_to_pose(i))
        fail("active flags do not match the pose links of the information matrix");
      meta[i].id = sl.id;
      meta[i].observations = sl.observations;
      meta[i].last_seen = static_cast<std::int64_t>(s.extra[kExtraHeader + i]);
    }
    info_ = std::move(info);
    index_ = std::move(index);
    meta_ = std::move(meta);
    mu_r_ = s.mean.head<3>();
    xi_r_ = s.xi.head<3>();
    mu_.resize(N);
    xi_.resize(N);
    for (std::uint32_t i = 0; i < N; ++i) {
      const auto o = static_cast<Eigen::Index>(Info::offset(i));
      mu_[i] = s.mean.segment<D>(o);
      xi_[i] = s.xi.segment<D>(o);
    }
    cursor_ = static_cast<std::size_t>(s.extra[2]);
    step_ = static_cast<std::int64_t>(s.extra[3]);
    sparsifications_ = static_cast<std::uint64_t>(s.extra[4]);
    next_auto_id_ = opt_.filter.auto_id_base + static_cast<std::uint64_t>(std::max(0.0, s.extra[5]));
    for (const auto& m : meta_)
      if (m.id >= opt_.filter.auto_id_base) next_auto_id_ = std::max(next_auto_id_, m.id + 1);
    rebuild_scratch_and_grid();
    touch();
  }

  std::vector<std::uint64_t> active_ids() const override {
    std::vector<std::uint64_t> ids;
    for (std::size_t s = 0; s < info_.num_pose_links(); ++s) ids.push_back(meta_[info_.pose_link_landmark(s)].id);
    return ids;
  }
  Eigen::SparseMatrix<double> information_matrix() const override { return info_.to_sparse(); }
  Eigen::VectorXd information_vector() const override { return full_xi(); }
  Eigen::VectorXd mean_vector() const override {
    Eigen::VectorXd m(static_cast<Eigen::Index>(info_.dim()));
    m.head<3>() = mu_r_;
    for (std::uint32_t i = 0; i < mu_.size(); ++i) m.segment<D>(static_cast<Eigen::Index>(Info::offset(i))) = mu_[i];
    return m;
  }
  SeifStats stats() const override {
    SeifStats st;
    st.landmarks = mu_.size();
    st.active = info_.num_pose_links();
    st.links = info_.num_links();
    for (std::uint32_t i = 0; i < mu_.size(); ++i) st.max_degree = std::max(st.max_degree, info_.degree(i));
    st.memory_bytes = info_.memory_bytes();
    st.sparsifications = sparsifications_;
    st.relocations = relocations_;
    st.exact_cg = exact_cg_;
    st.exact_cg_failed = exact_cg_failed_;
    st.exact_cholesky = exact_cholesky_;
    st.exact_cg_last_iterations = cg_last_iterations_;
    st.exact_cg_last_residual = cg_last_residual_;
    return st;
  }

 private:
  static constexpr std::int64_t kNoCell = std::numeric_limits<std::int64_t>::min();
  struct Meta {
    std::uint64_t id{0};
    std::uint32_t observations{0};
    std::int64_t last_seen{0};   // update() count of the last observation
    std::int64_t cell{kNoCell};  // association grid cell of the mean
  };

  void touch() { ++version_; }

  Eigen::VectorXd full_xi() const {
    Eigen::VectorXd x(static_cast<Eigen::Index>(info_.dim()));
    x.head<3>() = xi_r_;
    for (std::uint32_t i = 0; i < xi_.size(); ++i) x.segment<D>(static_cast<Eigen::Index>(Info::offset(i))) = xi_[i];
    return x;
  }

  /// μ = Ω⁻¹ ξ: conjugate gradients on a large state, the sparse Cholesky factorization otherwise or
  /// when CG fails.
  bool solve_exact(Eigen::VectorXd* x) const {
    const Eigen::VectorXd b = full_xi();
    if (solve_cg(b, x)) return true;
    const Eigen::SparseMatrix<double> S = info_.to_sparse_lower();
    SparseLLT llt(S);
    ++exact_cholesky_;
    if (llt.info() != Eigen::Success) return false;
    *x = llt.solve(b);
    return x->allFinite();
  }

  /// Ω x = b by CG (pcg) from the filter's μ, when the state has at least exact_cg_min_dim dimensions.
  /// False (x unspecified) when the state is smaller or CG failed: the caller factorizes.
  bool solve_cg(const Eigen::VectorXd& b, Eigen::VectorXd* x) const {
    if (opt_.exact_cg_min_dim <= 0 || info_.dim() < static_cast<std::size_t>(opt_.exact_cg_min_dim)) return false;
    *x = mean_vector();
    if (pcg(b, *x)) {
      ++exact_cg_;
      return true;
    }
    ++exact_cg_failed_;
    return false;
  }

  /// Ω x = b by conjugate gradients, preconditioned with Ω's block diagonal M (the 3×3 pose block and
  /// every landmark's D×D block, inverted once), matrix-free on the block-sparse storage: one Ω·p
  /// (O(nnz)) per iteration, O(n) scratch memory reused across calls, started at x. Converged when the
  /// TRUE residual ‖b − Ω x‖ ≤ exact_cg_tolerance ‖b‖: the recursively updated residual drifts away
  /// from it in floating point, so when it passes the true one is recomputed, and the iteration
  /// restarts from it if that does not pass. False on a breakdown (pᵀΩp ≤ 0 or a block of M not
  /// positive definite: Ω is not PD), non-finite values or exact_cg_max_iterations (0: n) iterations.
  bool pcg(const Eigen::VectorXd& b, Eigen::VectorXd& x) const {
    const auto n = static_cast<Eigen::Index>(info_.dim());
    const auto N = static_cast<std::uint32_t>(mu_.size());
    cg_last_iterations_ = 0;
    cg_last_residual_ = std::numeric_limits<double>::infinity();
    if (b.size() != n || !b.allFinite()) return false;
    if (x.size() != n || !x.allFinite()) x = Eigen::VectorXd::Zero(n);
    // M⁻¹ by blocks.
    const Eigen::LLT<Eigen::Matrix3d> Lr(info_.pose());
    if (Lr.info() != Eigen::Success) return false;
    const Eigen::Matrix3d Mr_inv = Lr.solve(Eigen::Matrix3d::Identity());
    cg_minv_.resize(N);
    for (std::uint32_t i = 0; i < N; ++i) {
      const Eigen::LLT<MatD> Li(info_.diag(i));
      if (Li.info() != Eigen::Success) return false;
      cg_minv_[i] = Li.solve(MatD::Identity());
    }
    auto precondition = [&](const Eigen::VectorXd& r, Eigen::VectorXd& z) {
      z.resize(n);
      z.head<3>() = Mr_inv * r.head<3>();
      for (std::uint32_t i = 0; i < N; ++i) {
        const auto o = static_cast<Eigen::Index>(Info::offset(i));
        z.segment<D>(o) = cg_minv_[i] * r.segment<D>(o);
      }
    };
    Eigen::VectorXd& r = cg_r_;
    Eigen::VectorXd& z = cg_z_;
    Eigen::VectorXd& p = cg_p_;
    Eigen::VectorXd& q = cg_q_;
    const double b_norm = b.norm();
    if (b_norm == 0.0) {  // Ω PD: μ = 0
      x.setZero();
      cg_last_residual_ = 0.0;
      return true;
    }
    const double threshold = opt_.exact_cg_tolerance * b_norm;
    const int max_it = opt_.exact_cg_max_iterations > 0 ? opt_.exact_cg_max_iterations : static_cast<int>(n);
    info_.multiply(x, q);
    r = b - q;
    double r_norm = r.norm();
    int it = 0;
    while (r_norm > threshold && it < max_it) {
      // (Re)start from the true residual r.
      precondition(r, z);
      p = z;
      double rz = r.dot(z);
      while (it < max_it) {
        info_.multiply(p, q);
        const double pq = p.dot(q);
        if (!(pq > 0.0) || !std::isfinite(pq)) return false;  // breakdown: Ω not positive definite
        const double alpha = rz / pq;
        x.noalias() += alpha * p;
        r.noalias() -= alpha * q;
        ++it;
        if (r.norm() <= threshold) break;  // the recursive residual: verified below
        precondition(r, z);
        const double rz_next = r.dot(z);
        if (!std::isfinite(rz_next)) return false;
        p = z + (rz_next / rz) * p;
        rz = rz_next;
      }
      info_.multiply(x, q);
      r = b - q;
      r_norm = r.norm();
      if (!std::isfinite(r_norm)) return false;
    }
    cg_last_iterations_ = it;
    cg_last_residual_ = r_norm / b_norm;
    return r_norm <= threshold && x.allFinite();
  }

  LandmarkEstimate estimate_base(std::uint32_t i) const {
    LandmarkEstimate e;
    e.id = meta_[i].id;
    e.kind = model_.landmark_kind();
    e.observations = meta_[i].observations;
    e.active = info_.linked_to_pose(i);
    return e;
  }

  /// μ_θ to (-π, π], shifting ξ by Ω e_θ Δ (pose column: pose and active landmarks) so that the mean
  /// encoded by (Ω, ξ) moves with it.
  void wrap_heading() {
    const double w = core::wrap_angle(mu_r_(2));
    if (w == mu_r_(2)) return;
    const double d = w - mu_r_(2);
    xi_r_ += info_.pose().col(2) * d;
    for (std::size_t s = 0; s < info_.num_pose_links(); ++s)
      xi_[info_.pose_link_landmark(s)] += info_.pose_link(s).row(2).transpose() * d;
    mu_r_(2) = w;
  }

  // Coordinate descent (PR table 12.5): μ_i = Ω_ii⁻¹ (ξ_i − Σ_{k≠i} Ω_ik μ_k), over row i's non-zeros.
  void cd_pose() {
    const Eigen::Vector3d rhs = xi_r_ - info_.pose_off_diagonal_product(mu_);
    Eigen::LLT<Eigen::Matrix3d> llt(info_.pose());
    if (llt.info() != Eigen::Success) return;
    mu_r_ = llt.solve(rhs);
    wrap_heading();
  }
  void cd_landmark(std::uint32_t i) {
    const VecD rhs = xi_[i] - info_.off_diagonal_product(i, mu_r_, mu_);
    Eigen::LLT<MatD> llt(info_.diag(i));
    if (llt.info() != Eigen::Success) return;
    mu_[i] = llt.solve(rhs);
    regrid(i);
  }

  /// Block coordinate descent with (pose, active landmarks) as one block: solve Ω_LL μ_L = ξ_L − Ω_L,P μ_P
  /// (P: the passive landmarks linked to the active ones, at their current means).
  void solve_active_joint() {
    jset_.clear();
    for (std::size_t s = 0; s < info_.num_pose_links(); ++s) jset_.push_back(info_.pose_link_landmark(s));
    const Eigen::MatrixXd M = gather(jset_);
    Eigen::VectorXd b(M.rows());
    b.head<3>() = xi_r_;
    for (std::uint32_t a = 0; a < jset_.size(); ++a) scratch_pos_[jset_[a]] = a;
    for (std::uint32_t a = 0; a < jset_.size(); ++a) {
      const std::uint32_t i = jset_[a];
      VecD r = xi_[i];
      for (std::size_t k = 0; k < info_.degree(i); ++k) {
        const std::uint32_t j = info_.neighbor(i, k);
        if (scratch_pos_[j] == kNone) r.noalias() -= info_.link(i, k) * mu_[j];
      }
      b.segment<D>(3 + D * static_cast<Eigen::Index>(a)) = r;
    }
    for (std::uint32_t i : jset_) scratch_pos_[i] = kNone;
    Eigen::LLT<Eigen::MatrixXd> llt(M);
    if (llt.info() != Eigen::Success) return;
    const Eigen::VectorXd x = llt.solve(b);
    if (!x.allFinite()) return;
    mu_r_ = x.head<3>();
    for (std::uint32_t a = 0; a < jset_.size(); ++a) {
      mu_[jset_[a]] = x.segment<D>(3 + D * static_cast<Eigen::Index>(a));
      regrid(jset_[a]);
    }
    wrap_heading();
  }

  // ---- association grid over the landmark means (x, y) ----
  std::int64_t cell_of(double x, double y) const {
    const double c = opt_.association_cell;
    const auto ix = static_cast<std::int64_t>(std::floor(x / c));
    const auto iy = static_cast<std::int64_t>(std::floor(y / c));
    return (ix << 32) ^ (iy & 0xffffffffLL);
  }
  /// After the landmarks were renumbered (restore, remove_landmarks): the per-landmark scratch and the
  /// association grid from the current means.
  void rebuild_scratch_and_grid() {
    scratch_pos_.assign(mu_.size(), kNone);
    grid_.clear();
    for (std::uint32_t i = 0; i < mu_.size(); ++i) {
      meta_[i].cell = kNoCell;
      regrid(i);
    }
  }
  void regrid(std::uint32_t i) {
    if (!mu_[i].allFinite()) return;
    const std::int64_t c = cell_of(mu_[i](0), mu_[i](1));
    Meta& m = meta_[i];
    if (c == m.cell) return;
    if (m.cell != kNoCell) {
      auto it = grid_.find(m.cell);
      if (it != grid_.end()) {
        auto& v = it->second;
        const auto p = std::find(v.begin(), v.end(), i);
        if (p != v.end()) {
          *p = v.back();
          v.pop_back();
        }
        if (v.empty()) grid_.erase(it);
      }
    }
    grid_[c].push_back(i);
    m.cell = c;
  }

  // ---- dense gathering of Ω over (pose, landmarks[0..]) ----
  Eigen::MatrixXd gather(const std::vector<std::uint32_t>& lms) const {
    const auto nL = static_cast<Eigen::Index>(3 + D * lms.size());
    Eigen::MatrixXd M = Eigen::MatrixXd::Zero(nL, nL);
    for (std::uint32_t a = 0; a < lms.size(); ++a) scratch_pos_[lms[a]] = a;
    M.topLeftCorner<3, 3>() = info_.pose();
    for (std::uint32_t a = 0; a < lms.size(); ++a) {
      const std::uint32_t i = lms[a];
      const Eigen::Index oa = 3 + D * a;
      M.template block<D, D>(oa, oa) = info_.diag(i);
      const std::uint32_t s = info_.pose_slot(i);
      if (s != kNone) {
        M.template block<3, D>(0, oa) = info_.pose_link(s);
        M.template block<D, 3>(oa, 0) = info_.pose_link(s).transpose();
      }
      for (std::size_t k = 0; k < info_.degree(i); ++k) {
        const std::uint32_t b = scratch_pos_[info_.neighbor(i, k)];
        if (b != kNone) M.template block<D, D>(oa, 3 + D * b) = info_.link(i, k);
      }
    }
    for (std::uint32_t i : lms) scratch_pos_[i] = kNone;
    return M;
  }

  /// Sparsification of the active landmarks m0 (PR table 12.4) over L = (x, m⁺, m⁰):
  ///   Ω̃ = Ω − Ω⁰ S_m0 (S_m0ᵀ Ω⁰ S_m0)⁻¹ S_m0ᵀ Ω⁰ + Ω⁰ S_x,m0 (S_x,m0ᵀ Ω⁰ S_x,m0)⁻¹ S_x,m0ᵀ Ω⁰
  ///         − Ω S_x (S_xᵀ Ω S_x)⁻¹ S_xᵀ Ω,      ξ̃ = ξ + (Ω̃ − Ω) μ,
  /// with Ω⁰ = Ω restricted to L (m⁻ = 0). All three terms live in L because the pose is linked only to
  /// active landmarks: O((A + |m0|)²) blocks, independent of N. The result has Ω̃_x,m0 = 0 exactly.
  void sparsify_indices(const std::vector<std::uint32_t>& m0) {
    lset_.clear();
    for (std::size_t s = 0; s < info_.num_pose_links(); ++s) {
      const std::uint32_t i = info_.pose_link_landmark(s);
      if (std::find(m0.begin(), m0.end(), i) == m0.end()) lset_.push_back(i);
    }
    const std::size_t n_plus = lset_.size();
    for (std::uint32_t i : m0) lset_.push_back(i);
    const Eigen::MatrixXd Om = gather(lset_);
    const Eigen::Index nL = Om.rows();
    const Eigen::Index o0 = 3 + D * static_cast<Eigen::Index>(n_plus);
    const Eigen::Index n0 = nL - o0;

    // T3 = Ω_{L,x} Ω_xx⁻¹ Ω_{x,L}
    Eigen::LLT<Eigen::Matrix3d> llt_x(Om.topLeftCorner<3, 3>());
    const Eigen::MatrixXd Cx = Om.leftCols(3);
    const Eigen::MatrixXd T3 = Cx * llt_x.solve(Cx.transpose());
    // T1 = Ω⁰_{L,m0} (Ω_m0m0)⁻¹ Ω⁰_{m0,L}
    const Eigen::MatrixXd C0 = Om.rightCols(n0);
    Eigen::LLT<Eigen::MatrixXd> llt_0(Om.bottomRightCorner(n0, n0));
    const Eigen::MatrixXd T1 = C0 * llt_0.solve(C0.transpose());
    // T2 = Ω⁰_{L,(x,m0)} (Ω_(x,m0)(x,m0))⁻¹ Ω⁰_{(x,m0),L}
    Eigen::MatrixXd Cx0(nL, 3 + n0);
    Cx0 << Cx, C0;
    Eigen::MatrixXd Bx0(3 + n0, 3 + n0);
    Bx0 << Om.topLeftCorner(3, 3), Om.topRightCorner(3, n0), Om.bottomLeftCorner(n0, 3), Om.bottomRightCorner(n0, n0);
    Eigen::LLT<Eigen::MatrixXd> llt_x0(Bx0);
    if (llt_x.info() != Eigen::Success || llt_0.info() != Eigen::Success || llt_x0.info() != Eigen::Success) return;
    const Eigen::MatrixXd T2 = Cx0 * llt_x0.solve(Cx0.transpose());
    Eigen::MatrixXd Delta = T2 - T1 - T3;  // Ω̃ − Ω over L
    Delta = (0.5 * (Delta + Delta.transpose())).eval();

    // ξ̃ = ξ + (Ω̃ − Ω) μ
    Eigen::VectorXd muL(nL);
    muL.head<3>() = mu_r_;
    for (std::size_t a = 0; a < lset_.size(); ++a) muL.segment<D>(3 + D * static_cast<Eigen::Index>(a)) = mu_[lset_[a]];
    const Eigen::VectorXd dxi = Delta * muL;
    xi_r_ += dxi.head<3>();
    for (std::size_t a = 0; a < lset_.size(); ++a)
      xi_[lset_[a]] += dxi.segment<D>(3 + D * static_cast<Eigen::Index>(a));

    // Ω̃: pose block, pose links of m⁺, no pose link for m⁰, landmark blocks over L.
    info_.pose() += Delta.topLeftCorner<3, 3>();
    info_.pose() = (0.5 * (info_.pose() + info_.pose().transpose())).eval();
    for (std::size_t a = 0; a < lset_.size(); ++a) {
      const std::uint32_t i = lset_[a];
      const Eigen::Index oa = 3 + D * static_cast<Eigen::Index>(a);
      if (a < n_plus) info_.pose_link(info_.pose_slot(i)) += Delta.template block<3, D>(0, oa);
      MatD& Dii = info_.diag(i);
      Dii += Delta.template block<D, D>(oa, oa);
      for (std::size_t b = a + 1; b < lset_.size(); ++b)
        info_.add_link(i, lset_[b], Delta.template block<D, D>(oa, 3 + D * static_cast<Eigen::Index>(b)));
    }
    for (std::uint32_t i : m0) info_.unlink_pose(i);
    sparsifications_ += m0.size();
  }

  // ---- measurement update ----
  bool linearize(const Observation& obs, std::uint32_t i, MatX3* H_r, MatX6* H_m, VecX6* e) const {
    const auto z_hat = model_.predict(pose(), VecX6(mu_[i]), H_r, H_m);
    if (!z_hat) return false;
    *e = model_.residual(obs.z, *z_hat);
    return e->allFinite();
  }

  /// The (pose, m_i) marginal covariance from the Markov blanket of m_i (PR §12.6): Ω restricted to
  /// the pose, m_i and up to blanket_max landmarks linked to either (m_i's neighbours by link strength,
  /// active ones first, then the pose's other active landmarks), inverted; the rest is conditioned on.
  Eigen::Matrix<double, 3 + D, 3 + D> blanket_joint(std::uint32_t i) const {
    blanket_.clear();
    blanket_.push_back(i);
    scratch_pos_[i] = 0;
    cand_.clear();
    // Candidates sorted by (active first, strongest link first, index).
    for (std::size_t k = 0; k < info_.degree(i); ++k) {
      const std::uint32_t j = info_.neighbor(i, k);
      cand_.emplace_back(info_.linked_to_pose(j) ? 0 : 1, -info_.link(i, k).norm(), j);
    }
    std::sort(cand_.begin(), cand_.end());
    const auto cap = static_cast<std::size_t>(opt_.blanket_max) + 1;
    for (const auto& c : cand_) {
      if (blanket_.size() >= cap) break;
      blanket_.push_back(std::get<2>(c));
      scratch_pos_[std::get<2>(c)] = 0;
    }
    if (blanket_.size() < cap) {
      cand_.clear();
      for (std::size_t s = 0; s < info_.num_pose_links(); ++s) {
        const std::uint32_t j = info_.pose_link_landmark(s);
        if (scratch_pos_[j] == kNone) cand_.emplace_back(0, -info_.pose_link(s).norm(), j);
      }
      std::sort(cand_.begin(), cand_.end());
      for (const auto& c : cand_) {
        if (blanket_.size() >= cap) break;
        blanket_.push_back(std::get<2>(c));
      }
    }
    for (std::uint32_t j : blanket_) scratch_pos_[j] = kNone;
    const Eigen::MatrixXd M = gather(blanket_);
    Eigen::LLT<Eigen::MatrixXd> llt(M);
    Eigen::MatrixXd E = Eigen::MatrixXd::Zero(M.rows(), 3 + D);
    E.topLeftCorner(3 + D, 3 + D).setIdentity();
    const Eigen::MatrixXd X = llt.solve(E);
    Eigen::Matrix<double, 3 + D, 3 + D> J = X.topRows(3 + D);
    return 0.5 * (J + J.transpose());
  }

  std::optional<Innovation> innovation_from(const Observation& obs, std::uint32_t i, const MatX3& H_r, const MatX6& H_m,
                                            const VecX6& e) const {
    const Eigen::Matrix<double, 3 + D, 3 + D> J = blanket_joint(i);
    Eigen::MatrixXd H(model_.z_dim(), 3 + D);
    H << H_r, H_m;
    Innovation inn;
    inn.e = e;
    inn.S = H * J * H.transpose() + obs.R;
    inn.S = (0.5 * (inn.S + inn.S.transpose())).eval();
    Eigen::LDLT<MatX6> ldlt(inn.S);
    if (ldlt.info() != Eigen::Success || !(ldlt.vectorD().array() > 0).all()) return std::nullopt;
    inn.mahalanobis2 = e.dot(ldlt.solve(e));
    return inn;
  }

  /// Ω += Hᵀ R⁻¹ H, ξ += Hᵀ R⁻¹ (e + H μ̄) for an active landmark i (§5.4, note the + H μ̄).
  bool information_update(const Observation& obs, std::uint32_t i, const MatX3& H_r, const MatX6& H_m, const VecX6& e) {
    MatX6 Rinv;
    if (!detail::invert_spd(obs.R, Rinv)) return false;
    const Eigen::Matrix<double, Eigen::Dynamic, 3, 0, 6, 3> Hr = H_r;
    const Eigen::Matrix<double, Eigen::Dynamic, D, 0, 6, D> Hm = H_m;
    const VecX6 v = e + Hr * mu_r_ + Hm * mu_[i];
    const VecX6 Rv = Rinv * v;
    const Eigen::Matrix<double, 3, Eigen::Dynamic, 0, 3, 6> HrT_Rinv = Hr.transpose() * Rinv;
    const Eigen::Matrix<double, D, Eigen::Dynamic, 0, D, 6> HmT_Rinv = Hm.transpose() * Rinv;
    info_.pose() += HrT_Rinv * Hr;
    info_.pose_link(info_.link_pose(i)) += HrT_Rinv * Hm;
    info_.diag(i) += HmT_Rinv * Hm;
    xi_r_ += Hr.transpose() * Rv;
    xi_[i] += Hm.transpose() * Rv;
    return true;
  }

  /// Appends a landmark initialized from `obs` (§3.1 augmentation in information form, see eif.cpp).
  bool add_landmark(const Observation& obs, std::uint64_t id) {
    const auto init = model_.initialize(pose(), obs);
    if (!init || init->m.size() != D || !init->m.allFinite()) return false;
    MatX6 Ninv;
    if (!detail::augmentation_information(*init, obs.R, Ninv)) return false;
    const Eigen::Matrix<double, D, 3> G_r = init->G_r;
    const MatD Ni = Ninv;
    const VecD m0 = init->m;
    const VecD c = m0 - G_r * mu_r_;
    const Mat3D GtN = G_r.transpose() * Ni;
    const std::uint32_t i = info_.add_landmark();
    const std::uint32_t s = info_.link_pose(i);
    info_.pose() += GtN * G_r;
    info_.pose_link(s) = -GtN;
    info_.diag(i) = Ni;
    xi_r_ -= GtN * c;
    xi_.push_back(Ni * c);
    mu_.push_back(m0);
    Meta m;
    m.id = id;
    m.observations = 1;
    m.last_seen = step_;
    meta_.push_back(m);
    index_[id] = i;
    scratch_pos_.push_back(kNone);
    regrid(i);
    return true;
  }

  /// Id-less observations: Mahalanobis nearest neighbour with a χ² gate (§5.1), one-to-one within the
  /// frame (greedy in increasing distance, as associate_nearest_neighbour does), among the landmarks
  /// whose means lie within association_radius of the back-projected observation (spatial grid: O(the
  /// landmarks nearby), never a scan of the map), with Markov-blanket marginals (PR §12.6).
  std::vector<Assigned> associate_frame(const std::vector<Observation>& observations) const {
    std::vector<Assigned> out(observations.size());
    std::vector<std::tuple<double, std::size_t, std::uint32_t>> pairs;
    const double R = opt_.association_radius, c = opt_.association_cell;
    for (std::size_t k = 0; k < observations.size(); ++k) {
      const Observation& obs = observations[k];
      if (obs.landmark_id != 0 || !detail::observation_ok(obs, model_.z_dim())) continue;
      const auto init = model_.initialize(pose(), obs);
      if (!init || init->m.size() < 2) continue;
      const double px = init->m(0), py = init->m(1);
      const auto x0 = static_cast<std::int64_t>(std::floor((px - R) / c));
      const auto x1 = static_cast<std::int64_t>(std::floor((px + R) / c));
      const auto y0 = static_cast<std::int64_t>(std::floor((py - R) / c));
      const auto y1 = static_cast<std::int64_t>(std::floor((py + R) / c));
      for (std::int64_t ix = x0; ix <= x1; ++ix) {
        for (std::int64_t iy = y0; iy <= y1; ++iy) {
          const auto it = grid_.find((ix << 32) ^ (iy & 0xffffffffLL));
          if (it == grid_.end()) continue;
          for (std::uint32_t j : it->second) {
            const double dx = mu_[j](0) - px, dy = mu_[j](1) - py;
            if (dx * dx + dy * dy > R * R) continue;
            MatX3 hr;
            MatX6 hm;
            VecX6 ej;
            if (!linearize(obs, j, &hr, &hm, &ej)) continue;
            const auto inn = innovation_from(obs, j, hr, hm, ej);
            if (inn && inn->mahalanobis2 < gate_) pairs.emplace_back(inn->mahalanobis2, k, j);
          }
        }
      }
    }
    std::sort(pairs.begin(), pairs.end());
    std::vector<std::uint32_t> used;
    for (const auto& [d2, k, j] : pairs) {
      if (out[k].index != kNone || std::find(used.begin(), used.end(), j) != used.end()) continue;
      out[k].index = j;
      out[k].mahalanobis2 = d2;
      used.push_back(j);
    }
    // Known ids: the landmark if the filter has it.
    for (std::size_t k = 0; k < observations.size(); ++k) {
      if (observations[k].landmark_id == 0) continue;
      const auto it = index_.find(observations[k].landmark_id);
      if (it != index_.end()) out[k].index = it->second;
    }
    return out;
  }

  std::uint64_t observe_impl(const Observation& obs, const Assigned& assigned, UpdateReport* rep) {
    if (!detail::observation_ok(obs, model_.z_dim())) {
      ++rep->rejected;
      return 0;
    }
    if (assigned.index == kNone) {
      // A new landmark (§6): the given id, or the next automatic one.
      const std::uint64_t id = obs.landmark_id != 0 ? obs.landmark_id : next_auto_id_;
      if (!add_landmark(obs, id)) {
        ++rep->rejected;
        return 0;
      }
      if (obs.landmark_id == 0) ++next_auto_id_;
      ++rep->new_landmarks;
      return id;
    }
    const std::uint32_t i = assigned.index;
    if (!info_.linked_to_pose(i)) {
      // (Re-)activation: refresh the possibly stale mean of a passive landmark before linearizing.
      info_.link_pose(i);
      if (!exact_) cd_landmark(i);
    }
    MatX3 H_r;
    MatX6 H_m;
    VecX6 e;
    if (!linearize(obs, i, &H_r, &H_m, &e)) {
      ++rep->rejected;
      return 0;
    }
    double d2 = assigned.mahalanobis2;
    const bool known = obs.landmark_id != 0;
    if (known && (opt_.nis || opt_.filter.gate_known_ids)) {
      const auto inn = innovation_from(obs, i, H_r, H_m, e);
      if (!inn || (opt_.filter.gate_known_ids && inn->mahalanobis2 >= gate_)) {
        ++rep->rejected;
        return 0;
      }
      d2 = inn->mahalanobis2;
    }
    if (!information_update(obs, i, H_r, H_m, e)) {
      ++rep->rejected;
      return 0;
    }
    ++meta_[i].observations;
    meta_[i].last_seen = step_;
    ++rep->updates;
    if (std::isfinite(d2)) rep->nis_sum += d2;
    if (exact_) {
      recover_mean_exact();
    } else if (refine_ == Refine::kCoordinate) {
      cd_landmark(i);
      cd_pose();
    } else if (refine_ == Refine::kJoint) {
      solve_active_joint();
    }
    return meta_[i].id;
  }

  const SeifOptions& opt_;
  const MeasurementModel& model_;
  UnicycleModel motion_;
  double gate_;
  bool exact_;
  bool joint_;
  bool eseif_;
  enum class Refine { kNone, kCoordinate, kJoint } refine_;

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

}  // namespace

// ---------------------------------------------------------------------------------------------------
// Seif: dispatch to the block size of the model.
// ---------------------------------------------------------------------------------------------------
Seif::Seif(const SeifOptions& options, std::shared_ptr<const MeasurementModel> model)
    : opt_(options), model_(std::move(model)) {
  if (!model_) throw std::invalid_argument("Seif: null measurement model");
  opt_.validate();
  switch (model_->landmark_dim()) {
    case 2:
      impl_ = std::make_unique<SeifCore<2>>(opt_, *model_);
      break;
    case 3:
      impl_ = std::make_unique<SeifCore<3>>(opt_, *model_);
      break;
    case 6:
      impl_ = std::make_unique<SeifCore<6>>(opt_, *model_);
      break;
    default:
      throw std::invalid_argument("Seif: unsupported landmark dimension " + std::to_string(model_->landmark_dim()));
  }
}
Seif::~Seif() = default;

void Seif::initialize(const core::Pose2& r0, const Eigen::Matrix3d& P0) { impl_->initialize(r0, P0); }
void Seif::predict(const Control& u) { impl_->predict(u); }
UpdateReport Seif::update(const std::vector<Observation>& observations) { return impl_->update(observations); }
core::Pose2 Seif::pose() const { return impl_->pose(); }
Eigen::Matrix3d Seif::pose_covariance() const { return impl_->pose_covariance(); }
std::size_t Seif::num_landmarks() const { return impl_->num_landmarks(); }
bool Seif::has_landmark(std::uint64_t id) const { return impl_->has_landmark(id); }
std::vector<std::uint64_t> Seif::landmark_ids() const { return impl_->landmark_ids(); }
std::optional<LandmarkEstimate> Seif::landmark(std::uint64_t id) const { return impl_->landmark(id); }
std::vector<LandmarkEstimate> Seif::landmarks() const { return impl_->landmarks(); }
std::optional<Innovation> Seif::innovation(const Observation& obs, std::uint64_t id) const {
  return impl_->innovation(obs, id);
}
FilterSnapshot Seif::snapshot() const { return impl_->snapshot(); }
void Seif::restore(const FilterSnapshot& snapshot) { impl_->restore(snapshot); }
bool Seif::recover_mean_exact() { return impl_->recover_mean_exact(); }
void Seif::recover_mean_amortized(int sweeps, int batch) { impl_->recover_mean_amortized(sweeps, batch); }
void Seif::recover_active_joint() { impl_->recover_active_joint(); }
std::uint64_t Seif::observe(const Observation& obs) { return impl_->observe(obs); }
void Seif::sparsify(const std::vector<std::uint64_t>& deactivate) { impl_->sparsify(deactivate); }
std::size_t Seif::remove_landmarks(const std::vector<std::uint64_t>& ids) {
  return opt_.archiving ? impl_->remove_landmarks(ids) : 0;
}
bool Seif::add_landmark_noise(std::uint64_t id, const MatX6& Q) {
  return opt_.landmark_noise && impl_->add_landmark_noise(id, Q);
}
bool Seif::insert_landmark(const LandmarkEstimate& landmark) {
  return opt_.archiving && impl_->insert_landmark(landmark);
}
std::vector<std::uint64_t> Seif::active_ids() const { return impl_->active_ids(); }
Eigen::SparseMatrix<double> Seif::information_matrix() const { return impl_->information_matrix(); }
Eigen::VectorXd Seif::information_vector() const { return impl_->information_vector(); }
Eigen::VectorXd Seif::mean_vector() const { return impl_->mean_vector(); }
SeifStats Seif::stats() const { return impl_->stats(); }

}  // namespace dvslam::estimation
