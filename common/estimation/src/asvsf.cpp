#include "dvslam/estimation/asvsf.hpp"

#include <cmath>
#include <limits>

namespace dvslam::estimation {
namespace {

[[noreturn]] void fail(const std::string& key, const std::string& reason) { throw core::ConfigError("<asvsf options>", key, reason); }

}  // namespace

void AsvsfOptions::load(core::ConfigNode& n) {
  n.get("gamma", gamma, core::Range{0.0, 1.0, true});
  n.get("psi_min", psi_min, core::Range{0.0, 1e12});
  n.get("psi_max", psi_max, core::Range{0.0, 1e12, false, true});
  n.get("epsilon", epsilon, core::Range{0.0, 1.0, false, true});
  std::string p = to_string(pinv);
  if (n.get("pinv", p, {"basic", "covariance"})) pinv = parse_pseudo_inverse(p);
  std::string gf = gain_form == GainForm::kDiagonal ? "diagonal" : "matrix";
  if (n.get("gain", gf, {"diagonal", "matrix"})) gain_form = gf == "diagonal" ? GainForm::kDiagonal : GainForm::kMatrix;
  n.get("reacquire_after_s", reacquire_after_s, core::Range{0.0, 1e12});
  validate();
}

void AsvsfOptions::validate() const {
  if (!(gamma >= 0.0 && gamma < 1.0)) fail("gamma", "must be in [0, 1)");
  if (!(psi_min >= 0.0)) fail("psi_min", "must be >= 0");
  if (!(psi_max > 0.0 && psi_max >= psi_min) || !std::isfinite(psi_max)) fail("psi_max", "must be finite, > 0 and >= psi_min");
  if (!(epsilon > 0.0)) fail("epsilon", "must be > 0");
  if (!(reacquire_after_s >= 0.0)) fail("reacquire_after_s", "must be >= 0");
}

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
