#pragma once
/// The SVSF and ASVSF gains in measurement space (ALGORITHMS.md §5.2, §5.3), as free functions so
/// that their edge cases (zero / tiny innovation components, the Ψ clamp) can be tested directly.
/// The state-space gain is K = H⁺ diag(g); both are computed without dividing by the innovation e.
#include <string>

#include "dvslam/core/options.hpp"
#include "dvslam/estimation/types.hpp"

namespace dvslam::estimation {

/// Which pseudo-inverse maps the measurement-space correction to the state (§5.2):
/// kBasic: Moore–Penrose H⁺ = Hᵀ (H Hᵀ)⁻¹ (only the pose and landmark-j columns of H are non-zero);
/// kCovariance: H⁺_P = P Hᵀ (H P Hᵀ)⁻¹.
/// The library default is kCovariance (issue 19: what every deployment and the visual runs use; with
/// H⁺ a live run drifts, see estimator_asvsf.yaml); the paper's reproduction and MRCLAM pin kBasic.
enum class PseudoInverse { kBasic, kCovariance };
inline const core::EnumNames<PseudoInverse> kPseudoInverseNames{{"basic", PseudoInverse::kBasic},
                                                                {"covariance", PseudoInverse::kCovariance}};

/// sat(w) = w if |w| ≤ 1 else sign(w).
inline double saturate(double w) { return w > 1.0 ? 1.0 : (w < -1.0 ? -1.0 : w); }

/// Moore–Penrose pseudo-inverse by SVD (singular values below max(rows, cols)·ε·σ_max are dropped).
MatX6 pseudo_inverse(const MatX6& A);

/// §5.2 SVSF: g_i = a_i/ψ_i if |e_i| ≤ ψ_i, else a_i/|e_i| — i.e. a_i sat(e_i/ψ_i)/e_i without the
/// division by e (g_i is finite for e_i = 0). `psi` must be > 0 (it is floored at 1e-300).
VecX6 svsf_gain(const VecX6& e, const VecX6& a, const VecX6& psi);

/// The ASVSF gain of §5.3.
struct AdaptiveGain {
  MatX6 Psi;          ///< the boundary layer Ψ after clamping its diagonal (m×m)
  MatX6 Psi_inv;      ///< pinv(Ψ)
  VecX6 w;            ///< Ψ⁻¹ e
  VecX6 correction;   ///< a ∘ sat(w): the measurement-space correction, K e = H⁺ correction
  VecX6 g;            ///< the diagonal gain for the covariance update, K = H⁺ diag(g) (§5.3)
  /// The measurement-space gain as a full matrix: G = diag(a_i / max(1, |w_i|)) Ψ⁻¹, so that
  /// G e = a ∘ sat(w) exactly without any division by e (K = H⁺ G). [choice] alternative to g.
  MatX6 G;
};
struct AdaptiveGainOptions {
  double psi_min{0.0};    ///< floor of the positive Ψ_ii (measurement units); 0: none
  double psi_max{30.0};   ///< bound of the positive Ψ_ii: the paper's limit "30"
  double epsilon{1e-9};   ///< floor of Ā's diagonal and the |e_i| below which g_i takes its limit
};
/// Ψ = (Ā⁻¹ H P Hᵀ S⁻¹)⁻¹ = S (H P Hᵀ)⁺ Ā with Ā = diag(max(a, ε)); the positive Ψ_ii (the layer
/// widths) clamped to [ψ_min, ψ_max], negative ones kept (correlated axes; see AsvsfOptions::psi_min);
/// w = Ψ⁺ e; g_i = a_i sat(w_i)/e_i, or a_i (Ψ⁺)_ii where |e_i| < ε; G as above.
AdaptiveGain asvsf_gain(const VecX6& e, const VecX6& a, const MatX6& HPHt, const MatX6& S, const AdaptiveGainOptions& opt);

}  // namespace dvslam::estimation
