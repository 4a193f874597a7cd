#pragma once
/// SVSF-SLAM (ALGORITHMS.md §5.2; the paper §IV-A with the covariance form of Gadsden & Habibi 2010):
/// a fixed smoothing boundary layer ψ, memory γ of the a posteriori error ē_j per landmark.
#include <cmath>
#include <vector>

#include "dvslam/core/config.hpp"
#include "dvslam/estimation/covariance_filter.hpp"
#include "dvslam/estimation/svsf_gain.hpp"

namespace dvslam::estimation {

struct SvsfOptions {
  /// Memory / convergence rate γ, 0 ≤ γ < 1 (a = |e⁻| + γ|ē_j|). [choice] 0.1.
  double gamma{0.1};
  /// The boundary layer width ψ per measurement axis (measurement units: m, or m and rad). Empty: ψ_i =
  /// psi_sigma_multiple · √R_ii of each observation (§5.2 default: 5σ of the measurement noise).
  std::vector<double> psi;
  double psi_sigma_multiple{5.0};
  PseudoInverse pinv{PseudoInverse::kCovariance};
  /// A landmark not updated for longer than this (filter time, s) is "re-acquired": ē_j ← 0.
  double reacquire_after_s{1.0};

  /// Keys: gamma, psi (list), psi_sigma_multiple, pinv (basic|covariance), reacquire_after_s.
  template <class V>
  void fields(V& v) {
    v("gamma", gamma, core::Range{0.0, 1.0, true});
    v("psi", psi);
    bool psi_ok = true;
    for (double p : psi) psi_ok = psi_ok && p > 0.0 && std::isfinite(p);
    v.require(psi_ok, "psi", "every element must be finite and > 0");
    v("psi_sigma_multiple", psi_sigma_multiple, core::Range{0.0, 1e6, false, true});
    v("pinv", pinv, kPseudoInverseNames);
    v("reacquire_after_s", reacquire_after_s, core::Range{0.0, 1e12});
  }
  void load(core::ConfigNode& n) { core::load_options(n, *this); }
  /// Throws core::ConfigError when a value is out of range.
  void validate() const { core::check_options(*this, "svsf"); }
};

class SvsfSlam final : public CovarianceSlamFilter {
 public:
  SvsfSlam(std::shared_ptr<const MeasurementModel> model, FilterOptions common = {}, SvsfOptions options = {});
  std::string kind() const override { return "svsf"; }
  const SvsfOptions& svsf_options() const { return svsf_; }

 protected:
  /// a = |e⁻| + γ|ē_j|; g = svsf_gain(e⁻, a, ψ); K = H⁺ diag(g); X ← X⁻ + K e⁻; Joseph update of P;
  /// ē_j ← z − h(X⁺).
  bool correct(const Observation& obs, Linearization& lin, UpdateReport& report) override;

 private:
  SvsfOptions svsf_;
};

}  // namespace dvslam::estimation
