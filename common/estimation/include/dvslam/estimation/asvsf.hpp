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
  /// Clamp of diag Ψ (measurement units): [psi_min, psi_max], psi_max = 30 as in the paper.
  double psi_min{1e-3};
  double psi_max{30.0};
  /// Floor of Ā's diagonal, and the |e_i| below which the gain takes its limit a_i (Ψ⁻¹)_ii.
  double epsilon{1e-9};
  PseudoInverse pinv{PseudoInverse::kBasic};
  /// A landmark not updated for longer than this (filter time, s) is "re-acquired": ē_j ← 0.
  double reacquire_after_s{1.0};

  /// Keys: gamma, psi_min, psi_max, epsilon, pinv (basic|covariance), reacquire_after_s.
  void load(core::ConfigNode& n);
  void validate() const;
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
