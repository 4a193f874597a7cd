#pragma once
/// EKF-SLAM (ALGORITHMS.md §5.1; PR table 10.1): the baseline covariance filter.
#include "dvslam/core/config.hpp"
#include "dvslam/core/options.hpp"
#include "dvslam/estimation/covariance_filter.hpp"

namespace dvslam::estimation {

struct EkfOptions {
  /// true: Joseph form P ← (I−KH)P(I−KH)ᵀ + KRKᵀ (default, §5.1); false: P ← P − K S Kᵀ.
  bool joseph{true};
  template <class V>
  void fields(V& v) {
    v("joseph", joseph);
  }
  void load(core::ConfigNode& n) { core::load_options(n, *this); }
};

class EkfSlam final : public CovarianceSlamFilter {
 public:
  EkfSlam(std::shared_ptr<const MeasurementModel> model, FilterOptions common = {}, EkfOptions options = {});
  std::string kind() const override { return "ekf"; }
  const EkfOptions& ekf_options() const { return ekf_; }

 protected:
  /// e = z − h(X⁻); S = H P Hᵀ + R; K = P Hᵀ S⁻¹; X ← X + K e; Joseph update of P.
  bool correct(const Observation& obs, Linearization& lin, UpdateReport& report) override;

 private:
  EkfOptions ekf_;
};

}  // namespace dvslam::estimation
