#include "dvslam/estimation/asvsf.hpp"

#include <cmath>
#include <limits>

namespace dvslam::estimation {

AsvsfSlam::AsvsfSlam(std::shared_ptr<const MeasurementModel> model, FilterOptions common, AsvsfOptions options)
    : CovarianceSlamFilter(std::move(model), common), asvsf_(options) {
  asvsf_.validate();
}

bool AsvsfSlam::correct(const Observation& obs, Linearization& lin, UpdateReport& report) {
  const int m = static_cast<int>(lin.e.size());
  const int d = static_cast<int>(lin.H_m.cols());
  const VecX6 e_bar = memory_error(lin.index, m, asvsf_.reacquire_after_s);
  const VecX6 a = lin.e.cwiseAbs() + asvsf_.gamma * e_bar.cwiseAbs();
  const AdaptiveGain gain = asvsf_gain(lin.e, a, lin.HPHt, lin.S, asvsf_.gain_options());
  if (!gain.g.allFinite() || !gain.correction.allFinite()) return false;
  if (asvsf_.pinv == PseudoInverse::kBasic) {
    Eigen::MatrixXd H_A(m, 3 + d);
    H_A << lin.H_r, lin.H_m;
    const Eigen::MatrixXd Hp = H_A.transpose() * Eigen::MatrixXd(pseudo_inverse(MatX6(H_A * H_A.transpose())));
    const Eigen::MatrixXd K_A = asvsf_.gain_form == AsvsfOptions::GainForm::kDiagonal ? Eigen::MatrixXd(Hp * gain.g.asDiagonal())
                                                                                       : Eigen::MatrixXd(Hp * gain.G);
    if (!K_A.allFinite()) return false;
    // K e⁻ = H⁺ (a ∘ sat(Ψ⁻¹ e⁻)): no division by e in the state update.
    const Eigen::VectorXd dX = Hp * gain.correction;
    add_to_mean_local(lin, dX.head(3), dX.tail(d));
    joseph_update_local(K_A.topRows(3), K_A.bottomRows(d), lin);
  } else {
    const Eigen::MatrixXd Hp = lin.PHt * Eigen::MatrixXd(pseudo_inverse(lin.HPHt));
    const Eigen::MatrixXd K = asvsf_.gain_form == AsvsfOptions::GainForm::kDiagonal ? Eigen::MatrixXd(Hp * gain.g.asDiagonal())
                                                                                     : Eigen::MatrixXd(Hp * gain.G);
    if (!K.allFinite()) return false;
    add_to_mean(Hp * gain.correction);
    joseph_update_dense(K, lin);
  }
  Eigen::Vector3d psi_diag = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  for (int i = 0; i < std::min(m, 3); ++i) psi_diag(i) = gain.Psi(i, i);
  report.psi_diagonal.push_back(psi_diag);
  LandmarkSlot& s = state_.slot(lin.index);
  s.posterior_error = posterior_error(obs, lin.index);
  report.posterior_errors.push_back(s.posterior_error);
  return true;
}

}  // namespace dvslam::estimation
