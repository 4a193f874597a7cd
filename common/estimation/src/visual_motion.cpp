#include "dvslam/estimation/visual_motion.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <random>

#include "dvslam/core/rigid_fit.hpp"

namespace dvslam::estimation {

namespace {

using Mat36 = Eigen::Matrix<double, 3, 6>;
using Mat6 = Eigen::Matrix<double, 6, 6>;
using Vec6 = Eigen::Matrix<double, 6, 1>;

Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d S;
  S << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return S;
}

/// exp(δ) · T with δ = (ρ, φ): rotation by φ (angle-axis) about the origin, then translation by ρ.
core::Isometry3 retract(const Vec6& d, const core::Isometry3& T) {
  const Eigen::Vector3d phi = d.tail<3>();
  const double a = phi.norm();
  const Eigen::Matrix3d Rd = a < 1e-12 ? Eigen::Matrix3d::Identity() : Eigen::AngleAxisd(a, phi / a).toRotationMatrix();
  core::Isometry3 out = core::Isometry3::Identity();
  out.linear() = Rd * T.linear();
  out.translation() = Rd * T.translation() + d.head<3>();
  return out;
}

/// One correspondence linearized at T: residual (3rd row 0 for a left-only observation), inverse
/// covariance, Jacobian, Mahalanobis distance, residual dimension.
struct Term {
  Eigen::Vector3d r;
  Eigen::Matrix3d Cinv;
  Mat36 J;
  double e{0};
  int dim{3};
};

struct Camera {
  double fx, fy, cx, cy, b;
  core::Isometry3 T_C_B;
  Eigen::Matrix3d D3;  ///< pixel noise of (u, v, d)
};

bool term(const MotionPoint& m, const core::Isometry3& T, const Camera& cam, Term& t) {
  const Eigen::Matrix3d& R = T.linear();
  const Eigen::Vector3d p_curr = R.transpose() * (m.p - T.translation());
  const Eigen::Matrix3d R_CB = cam.T_C_B.linear();
  const Eigen::Vector3d q = cam.T_C_B * p_curr;
  if (!(q.z() > 0.1)) return false;
  const double X = q.x(), Y = q.y(), Z = q.z();
  Eigen::Matrix3d Jz;                          // ∂(u, v, d)/∂q
  Jz << cam.fx / Z, 0, -cam.fx * X / (Z * Z),  //
      0, cam.fy / Z, -cam.fy * Y / (Z * Z),    //
      0, 0, -cam.fx * cam.b / (Z * Z);
  const Eigen::Vector3d pred(cam.cx + cam.fx * X / Z, cam.cy + cam.fy * Y / Z, cam.fx * cam.b / Z);
  const bool stereo = m.disparity > 0 && cam.b > 0;
  t.dim = stereo ? 3 : 2;
  t.r = Eigen::Vector3d(m.uv.x() - pred.x(), m.uv.y() - pred.y(), stereo ? m.disparity - pred.z() : 0.0);
  // ∂p_curr/∂δ = Rᵀ [−I, [p]×]; the residual is z − ẑ.
  Mat36 Jp;
  Jp.leftCols<3>() = -R.transpose();
  Jp.rightCols<3>() = R.transpose() * skew(m.p);
  const Eigen::Matrix3d A = Jz * R_CB;
  t.J = -(A * Jp);
  const Eigen::Matrix3d Sq = A * R.transpose() * m.C * R * A.transpose();
  Eigen::Matrix3d C = cam.D3 + Sq;
  if (!stereo) {
    t.J.row(2).setZero();
    C.row(2).setZero();
    C.col(2).setZero();
    C(2, 2) = 1.0;
  }
  C = 0.5 * (C + C.transpose());
  Eigen::LLT<Eigen::Matrix3d> llt(C);
  if (llt.info() != Eigen::Success) return false;
  t.Cinv = llt.solve(Eigen::Matrix3d::Identity());
  if (!stereo) t.Cinv(2, 2) = 0.0;
  t.e = t.r.dot(t.Cinv * t.r);
  return std::isfinite(t.e);
}

/// Left-image reprojections within `px` of their observation under T.
std::size_t count_inliers(const std::vector<MotionPoint>& points, const std::vector<std::size_t>& use,
                          const core::Isometry3& T, const Camera& cam, double px) {
  const core::Isometry3 T_C_prev = cam.T_C_B * T.inverse();
  std::size_t n = 0;
  for (std::size_t i : use) {
    const Eigen::Vector3d q = T_C_prev * points[i].p;
    if (!(q.z() > 0.1)) continue;
    const double du = cam.cx + cam.fx * q.x() / q.z() - points[i].uv.x();
    const double dv = cam.cy + cam.fy * q.y() / q.z() - points[i].uv.y();
    n += du * du + dv * dv <= px * px;
  }
  return n;
}

/// The better start of `initial` and the RANSAC rigid fits of stereo–stereo triples.
core::Isometry3 initial_guess(const std::vector<MotionPoint>& points, const std::vector<std::size_t>& use,
                              const core::Isometry3& initial, const Camera& cam, const VisualMotionOptions& opt) {
  std::vector<std::size_t> stereo;
  for (std::size_t i : use)
    if (points[i].disparity > 0 && points[i].q.allFinite()) stereo.push_back(i);
  core::Isometry3 best = initial;
  std::size_t best_n = count_inliers(points, use, initial, cam, opt.ransac_px);
  if (stereo.size() < 3 || opt.ransac_iterations <= 0) return best;
  std::mt19937_64 rng(opt.ransac_seed);
  std::uniform_int_distribution<std::size_t> pick(0, stereo.size() - 1);
  std::vector<Eigen::Vector3d> src(3), dst(3);
  for (int it = 0; it < opt.ransac_iterations; ++it) {
    const std::size_t a = stereo[pick(rng)], b = stereo[pick(rng)], c = stereo[pick(rng)];
    if (a == b || b == c || a == c) continue;
    src = {points[a].q, points[b].q, points[c].q};  // current B_k
    dst = {points[a].p, points[b].p, points[c].p};  // previous B_{k−1}: p = T q
    const auto T = core::fit_rigid(src, dst);
    if (!T) continue;
    const std::size_t n = count_inliers(points, use, *T, cam, opt.ransac_px);
    if (n > best_n) {
      best_n = n;
      best = *T;
    }
  }
  // Local optimization (LO-RANSAC): refit on every stereo inlier of the best, while that gains.
  for (int pass = 0; pass < 3; ++pass) {
    const core::Isometry3 T_C_prev = cam.T_C_B * best.inverse();
    src.clear();
    dst.clear();
    for (std::size_t i : stereo) {
      const Eigen::Vector3d q = T_C_prev * points[i].p;
      if (!(q.z() > 0.1)) continue;
      const double du = cam.cx + cam.fx * q.x() / q.z() - points[i].uv.x(),
                   dv = cam.cy + cam.fy * q.y() / q.z() - points[i].uv.y();
      if (du * du + dv * dv > opt.ransac_px * opt.ransac_px) continue;
      src.push_back(points[i].q);
      dst.push_back(points[i].p);
    }
    const auto T = core::fit_rigid(src, dst);
    if (!T) break;
    const std::size_t n = count_inliers(points, use, *T, cam, opt.ransac_px);
    if (n <= best_n) break;
    best_n = n;
    best = *T;
  }
  return best;
}

/// Gauss–Newton on T from `T`. `truncated` false: Huber weights on the Mahalanobis distance (quadratic
/// inside the gate, linear outside; beyond 3× the gate radius, 9 × its χ², a gross outlier is left out).
/// `truncated` true: plain least squares over the correspondences inside the gate at the current T.
///
/// Why both: Huber's linear zone still pulls with weight √(k²/e). On KITTI raw 0005 a cyclist ahead
/// (u ≈ 1000 px, Z ≈ 8 m, e = 30-120 against the gate's 11.3) kept a weight of 0.3-0.6 in frames 70-80
/// and lengthened the motion by 2-3 cm per frame against the GPS/INS velocity; the covariance below is
/// that of the inliers alone, so the estimate should be too.
core::Status gauss_newton(const std::vector<MotionPoint>& points, const std::vector<std::size_t>& use,
                          const Camera& cam, double gate2, double gate3, bool truncated, int iterations,
                          core::Isometry3& T, int& done) {
  Term t;
  done = 0;
  for (int it = 0; it < iterations; ++it) {
    Mat6 H = Mat6::Zero();
    Vec6 g = Vec6::Zero();
    for (std::size_t i : use) {
      if (!term(points[i], T, cam, t)) continue;
      const double k2 = t.dim == 3 ? gate3 : gate2;
      if (t.e > (truncated ? 1.0 : 9.0) * k2) continue;
      const double w = t.e <= k2 ? 1.0 : std::sqrt(k2 / t.e);
      const Eigen::Matrix<double, 6, 3> JtW = t.J.transpose() * (w * t.Cinv);
      H += JtW * t.J;
      g += JtW * t.r;
    }
    Eigen::LDLT<Mat6> ldlt(H);
    if (ldlt.info() != Eigen::Success || ldlt.rcond() < 1e-12)
      return core::make_error("degenerate", "visual motion: singular normal equations");
    const Vec6 d = -ldlt.solve(g);
    if (!d.allFinite()) return core::make_error("degenerate", "visual motion: non-finite step");
    T = retract(d, T);
    done = it + 1;
    if (d.head<3>().norm() < 1e-7 && d.tail<3>().norm() < 1e-8) break;
  }
  return core::Ok{};
}

}  // namespace

core::Result<VisualMotion> estimate_visual_motion(const std::vector<MotionPoint>& points, const core::StereoRig& rig,
                                                  const core::Isometry3& initial, const VisualMotionOptions& opt) {
  Camera cam{
      rig.left.fx, rig.left.fy, rig.left.cx, rig.left.cy, rig.baseline, rig.T_B_C.inverse(), Eigen::Matrix3d::Zero()};
  const double s2 = opt.pixel_sigma * opt.pixel_sigma;
  cam.D3 << s2, 0, s2, 0, s2, 0, s2, 0, 2 * s2;  // §3.2: u_L and d = u_L − u_R share u_L's noise
  std::vector<std::size_t> use;
  use.reserve(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) {
    const auto& m = points[i];
    if (!m.p.allFinite() || !m.C.allFinite() || !m.uv.allFinite() || !std::isfinite(m.disparity)) continue;
    if (m.p.norm() > opt.max_range_m) continue;
    use.push_back(i);
  }
  VisualMotion out;
  out.correspondences = use.size();
  const std::size_t need = std::max<std::size_t>(opt.min_points, 6);
  if (use.size() < need)
    return core::make_error("too_few_points", "visual motion: " + std::to_string(use.size()) +
                                                  " usable correspondences, need " + std::to_string(need));
  // The gate per residual dimension: χ²(2) as configured, χ²(3) at the same tail probability.
  const double gate2 = opt.gate_chi2, gate3 = opt.gate_chi2 * (11.345 / 9.210);
  auto gate = [&](const Term& t) { return t.dim == 3 ? gate3 : gate2; };
  Term t;
  core::Isometry3 T = initial_guess(points, use, initial, cam, opt);
  // Huber first (a robust basin from the RANSAC start), then least squares on the gated inliers alone.
  if (auto st = gauss_newton(points, use, cam, gate2, gate3, false, opt.iterations, T, out.iterations); !st)
    return st.error();
  if (opt.inlier_iterations > 0) {
    int n = 0;
    if (auto st = gauss_newton(points, use, cam, gate2, gate3, true, opt.inlier_iterations, T, n); !st)
      return st.error();
    out.iterations += n;
  }
  // Covariance over the inliers at the solution.
  Mat6 H = Mat6::Zero();
  double chi2 = 0, dof = 0;
  std::size_t inliers = 0;
  for (std::size_t i : use) {
    if (!term(points[i], T, cam, t) || t.e > gate(t)) continue;
    H += t.J.transpose() * t.Cinv * t.J;
    chi2 += t.e;
    dof += t.dim;
    ++inliers;
  }
  out.inliers = inliers;
  if (inliers < need)
    return core::make_error("too_few_points",
                            "visual motion: " + std::to_string(inliers) + " inliers of " + std::to_string(use.size()));
  Eigen::LDLT<Mat6> ldlt(H);
  if (ldlt.info() != Eigen::Success || ldlt.rcond() < 1e-12)
    return core::make_error("degenerate", "visual motion: singular information");
  out.covariance = ldlt.solve(Mat6::Identity());
  out.covariance = 0.5 * (out.covariance + out.covariance.transpose());
  out.reduced_chi2 = dof > 6 ? chi2 / (dof - 6) : 0.0;
  double scale = opt.covariance_scale;
  if (opt.scale_by_fit && out.reduced_chi2 > 1.0) scale *= out.reduced_chi2;
  out.covariance *= scale;
  out.T_prev_curr = T;
  // (Δx, Δy, Δθ) of T under the left perturbation: t' = t + ρ − [t]× φ, yaw' ≈ yaw + φ_z.
  Eigen::Matrix<double, 3, 6> Jp = Eigen::Matrix<double, 3, 6>::Zero();
  const Eigen::Matrix3d St = -skew(T.translation());
  Jp.block<2, 3>(0, 0) = Eigen::Matrix<double, 2, 3>::Identity();
  Jp.block<2, 3>(0, 3) = St.topRows<2>();
  Jp(2, 5) = 1.0;
  out.planar_covariance = Jp * out.covariance * Jp.transpose();
  return out;
}

}  // namespace dvslam::estimation
