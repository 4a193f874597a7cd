#pragma once
/// ASVSF-SLAM (ALGORITHMS.md §5.3; the paper §IV-B, eqs. 23-30; Gadsden et al. 2011): the SVSF with a
/// time-varying boundary layer matrix Ψ that minimizes trace(P⁺).
#include "dvslam/core/config.hpp"
#include "dvslam/estimation/covariance_filter.hpp"
#include "dvslam/estimation/svsf_gain.hpp"

namespace dvslam::estimation {

struct AsvsfOptions {
  /// Memory / convergence rate γ, 0 ≤ γ < 1. [choice] 0.1.
  double gamma{0.1};
  /// Clamp of the positive diagonal entries of Ψ, the layer widths (measurement units), to
  /// [psi_min, psi_max]; psi_max = 30 as in the paper. Negative entries are left as they are: Ψ is full
  /// and non-symmetric, and with a stereo point's correlated x/y/z its diagonal is negative in 90 % of
  /// the updates of office_loop (8 % below −30). [choice] psi_min = 0 (no floor; Ψ⁻¹ is a
  /// pseudo-inverse). The spec's clamp of every diagonal entry to [1e-3, 30] rewrote Ψ in 92 % of those
  /// updates, so that inside the layer Ā Ψ⁻¹ was not H P Hᵀ S⁻¹ (the EKF's gain): two laps gave
  /// 0.11-0.24 m position RMSE over five perturbations of the run, against 0.06-0.09 m now.
  double psi_min{0.0};
  double psi_max{30.0};
  /// Floor of Ā's diagonal, and the |e_i| below which the gain takes its limit a_i (Ψ⁻¹)_ii.
  double epsilon{1e-9};
  PseudoInverse pinv{PseudoInverse::kCovariance};
  /// The gain used in the covariance update (the state correction K e = H⁺(a ∘ sat(Ψ⁻¹e)) is the same):
  /// kMatrix [choice, default]: K = H⁺ G, G = diag(a_i / max(1, |w_i|)) Ψ⁻¹ — no division by e; inside
  ///   the layer (unclamped) Ā Ψ⁻¹ = H P Hᵀ S⁻¹, i.e. the linear map actually applied to e, which is
  ///   what the Joseph form needs;
  /// kDiagonal: K = H⁺ diag(g), g_i = a_i sat(w_i)/e_i (the paper's form, ALGORITHMS.md §5.3). With a
  ///   non-diagonal Ψ, g_i is a ratio of two small numbers when e_i is small but not below ε: the
  ///   covariance then jumps, and rounding differences grow exponentially from step to step (the
  ///   rotated-world test diverges by 5e-4 rad in 60 steps), which is why it is not the default.
  enum class GainForm { kDiagonal, kMatrix } gain_form{GainForm::kMatrix};
  static inline const core::EnumNames<GainForm> kGainFormNames{{"diagonal", GainForm::kDiagonal},
                                                               {"matrix", GainForm::kMatrix}};
  /// A landmark not updated for longer than this (filter time, s) is "re-acquired": ē_j ← 0.
  double reacquire_after_s{1.0};

  /// Keys: gamma, psi_min, psi_max, epsilon, pinv (basic|covariance), gain (diagonal|matrix),
  /// reacquire_after_s.
  template <class V>
  void fields(V& v) {
    v("gamma", gamma, core::Range{0.0, 1.0, true});
    v("psi_min", psi_min, core::Range{0.0, 1e12});
    v("psi_max", psi_max, core::Range{0.0, 1e12, false, true});
    v.require(psi_max >= psi_min, "psi_max", "must be >= psi_min");
    v("epsilon", epsilon, core::Range{0.0, 1.0, false, true});
    v("pinv", pinv, kPseudoInverseNames);
    v("gain", gain_form, kGainFormNames);
    v("reacquire_after_s", reacquire_after_s, core::Range{0.0, 1e12});
  }
  void load(core::ConfigNode& n) { core::load_options(n, *this); }
  void validate() const { core::check_options(*this, "asvsf"); }
  AdaptiveGainOptions gain_options() const { return {psi_min, psi_max, epsilon}; }
};

class AsvsfSlam final : public CovarianceSlamFilter {
 public:
  AsvsfSlam(std::shared_ptr<const MeasurementModel> model, FilterOptions common = {}, AsvsfOptions options = {});
  std::string kind() const override { return "asvsf"; }
  const AsvsfOptions& asvsf_options() const { return asvsf_; }

 protected:
  /// S = H P Hᵀ + R; Ā = diag(|e⁻| + γ|ē_j|); Ψ = (Ā⁻¹ H P Hᵀ S⁻¹)⁻¹ clamped; X ← X⁻ + H⁺(a ∘ sat(Ψ⁻¹e⁻));
  /// K = H⁺ diag(g) in the Joseph update of P; ē_j ← z − h(X⁺). Publishes diag Ψ and ē_j.
  bool correct(const Observation& obs, Linearization& lin, UpdateReport& report) override;

 private:
  AsvsfOptions asvsf_;
};

}  // namespace dvslam::estimation
