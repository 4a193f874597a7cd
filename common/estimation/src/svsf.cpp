#include "dvslam/estimation/svsf.hpp"

#include <cmath>

namespace dvslam::estimation {

SvsfSlam::SvsfSlam(std::shared_ptr<const MeasurementModel> model, FilterOptions common, SvsfOptions options)
    : CovarianceSlamFilter(std::move(model), common), svsf_(std::move(options)) {
  svsf_.validate();
}

bool SvsfSlam::correct(const Observation& obs, Linearization& lin, UpdateReport& report) {
  const int m = static_cast<int>(lin.e.size());
  const int d = static_cast<int>(lin.H_m.cols());
  const VecX6 e_bar = memory_error(lin.index, m, svsf_.reacquire_after_s);
  const VecX6 a = lin.e.cwiseAbs() + svsf_.gamma * e_bar.cwiseAbs();
  VecX6 psi(m);
  if (!svsf_.psi.empty()) {
    if (static_cast<int>(svsf_.psi.size()) != m) return false;
    for (int i = 0; i < m; ++i) psi(i) = svsf_.psi[static_cast<std::size_t>(i)];
  } else {
    for (int i = 0; i < m; ++i) psi(i) = svsf_.psi_sigma_multiple * std::sqrt(std::max(obs.R(i, i), 0.0));
  }
  const VecX6 g = svsf_gain(lin.e, a, psi);
  if (!g.allFinite()) return false;
  if (svsf_.pinv == PseudoInverse::kBasic) {
    // H⁺ = Hᵀ (H Hᵀ)⁻¹ over the pose and landmark-j columns: a (3+d)×m local gain.
    Eigen::MatrixXd H_A(m, 3 + d);
    H_A << lin.H_r, lin.H_m;
    const Eigen::MatrixXd Hp = H_A.transpose() * Eigen::MatrixXd(pseudo_inverse(MatX6(H_A * H_A.transpose())));
    const Eigen::MatrixXd K_A = Hp * g.asDiagonal();
    if (!K_A.allFinite()) return false;
    const Eigen::VectorXd dX = K_A * lin.e;
    add_to_mean_local(lin, dX.head(3), dX.tail(d));
    joseph_update_local(K_A.topRows(3), K_A.bottomRows(d), lin);
  } else {
    // H⁺_P = P Hᵀ (H P Hᵀ)⁻¹: a dense n×m gain.
    const Eigen::MatrixXd K = lin.PHt * Eigen::MatrixXd(pseudo_inverse(lin.HPHt)) * g.asDiagonal();
    if (!K.allFinite()) return false;
    add_to_mean(K * lin.e);
    joseph_update_dense(K, lin);
  }
  LandmarkSlot& s = state_.slot(lin.index);
  s.posterior_error = posterior_error(obs, lin.index);
  report.posterior_errors.push_back(s.posterior_error);
  return true;
}

}  // namespace dvslam::estimation
