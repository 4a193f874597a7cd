#include "dvslam/estimation/svsf.hpp"

#include <cmath>

namespace dvslam::estimation {
namespace {

[[noreturn]] void fail(const std::string& key, const std::string& reason) { throw core::ConfigError("<svsf options>", key, reason); }

}  // namespace

void SvsfOptions::load(core::ConfigNode& n) {
  n.get("gamma", gamma, core::Range{0.0, 1.0, true});
  n.get("psi", psi);
  n.get("psi_sigma_multiple", psi_sigma_multiple, core::Range{0.0, 1e6, false, true});
  std::string p = to_string(pinv);
  if (n.get("pinv", p, {"basic", "covariance"})) pinv = parse_pseudo_inverse(p);
  n.get("reacquire_after_s", reacquire_after_s, core::Range{0.0, 1e12});
  validate();
}

void SvsfOptions::validate() const {
  if (!(gamma >= 0.0 && gamma < 1.0)) fail("gamma", "must be in [0, 1)");
  for (double p : psi)
    if (!(p > 0.0) || !std::isfinite(p)) fail("psi", "every element must be > 0");
  if (!(psi_sigma_multiple > 0.0)) fail("psi_sigma_multiple", "must be > 0");
  if (!(reacquire_after_s >= 0.0)) fail("reacquire_after_s", "must be >= 0");
}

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
