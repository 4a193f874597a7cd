#include "dvslam/estimation/ekf.hpp"

#include <Eigen/Cholesky>

namespace dvslam::estimation {

EkfSlam::EkfSlam(std::shared_ptr<const MeasurementModel> model, FilterOptions common, EkfOptions options)
    : CovarianceSlamFilter(std::move(model), common), ekf_(options) {}

bool EkfSlam::correct(const Observation& /*obs*/, Linearization& lin, UpdateReport& /*report*/) {
  // §5.1: K = P Hᵀ S⁻¹ (S symmetric positive definite, checked by linearize()).
  Eigen::LDLT<MatX6> ldlt(lin.S);
  if (ldlt.info() != Eigen::Success) return false;
  const Eigen::MatrixXd K = ldlt.solve(Eigen::MatrixXd(lin.PHt.transpose())).transpose();
  if (!K.allFinite()) return false;
  add_to_mean(K * lin.e);
  if (ekf_.joseph) {
    joseph_update_dense(K, lin);
  } else {
    auto P = state_.P();
    P.noalias() -= K * lin.PHt.transpose();  // P − K S Kᵀ = P − K (P Hᵀ)ᵀ for the optimal gain
  }
  return true;
}

}  // namespace dvslam::estimation
