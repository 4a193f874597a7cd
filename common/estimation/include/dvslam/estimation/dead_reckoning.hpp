#pragma once
/// Dead reckoning ("odometry"): the motion model alone (§2), observations ignored. The baseline every
/// SLAM filter must beat; behind the SlamFilter interface so tools treat it like any filter.
#include "dvslam/estimation/covariance_filter.hpp"

namespace dvslam::estimation {

class DeadReckoning final : public CovarianceSlamFilter {
 public:
  explicit DeadReckoning(std::shared_ptr<const MeasurementModel> model, FilterOptions common = {})
      : CovarianceSlamFilter(std::move(model), common) {}
  std::string kind() const override { return "odometry"; }
  /// Ignores every observation (reported as rejected, nothing associated).
  UpdateReport update(const std::vector<Observation>& observations) override;

 protected:
  bool correct(const Observation&, Linearization&, UpdateReport&) override { return false; }
};

}  // namespace dvslam::estimation
