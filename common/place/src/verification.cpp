#include "dvslam/place/verification.hpp"

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <random>

namespace dvslam::place {

std::vector<FeatureMatch> match_features(const FeatureSet& query, const std::vector<NodeId>& query_nodes,
                                         const FeatureSet& kf, const DirectIndex& kf_index,
                                         const VerificationOptions& options) {
  std::vector<FeatureMatch> out;
  if (query_nodes.size() != query.size()) return out;
  const float max_d2 = static_cast<float>(options.max_descriptor_distance * options.max_descriptor_distance);
  const float ratio2 = static_cast<float>(options.ratio * options.ratio);
  // best query match per keyframe feature, for the one-to-one rule
  std::vector<std::int32_t> claimed(kf.size(), -1);
  for (std::uint32_t q = 0; q < query.size(); ++q) {
    const auto [b, e] = kf_index.features_at(query_nodes[q]);
    float best = std::numeric_limits<float>::max(), second = best;
    std::uint32_t best_k = 0;
    for (const std::uint32_t* it = b; it != e; ++it) {
      if (options.check_laplacian && query.laplacian[q] != 0 && kf.laplacian[*it] != 0 &&
          query.laplacian[q] != kf.laplacian[*it])
        continue;
      const float d = distance2(query.descriptors[q], kf.descriptors[*it]);
      if (d < best) {
        second = best;
        best = d;
        best_k = *it;
      } else if (d < second) {
        second = d;
      }
    }
    if (best > max_d2) continue;
    if (second < std::numeric_limits<float>::max() && best >= ratio2 * second) continue;
    const std::int32_t prev = claimed[best_k];
    if (prev >= 0) {
      if (out[static_cast<std::size_t>(prev)].distance <= std::sqrt(best)) continue;
      out[static_cast<std::size_t>(prev)] = FeatureMatch{q, best_k, std::sqrt(best)};
    } else {
      claimed[best_k] = static_cast<std::int32_t>(out.size());
      out.push_back(FeatureMatch{q, best_k, std::sqrt(best)});
    }
  }
  std::sort(out.begin(), out.end(), [](const FeatureMatch& a, const FeatureMatch& b) { return a.q < b.q; });
  return out;
}

namespace {

// Residual test of one pair under T: Mahalanobis (with a cheap rotation-invariant pre-test) or fixed.
struct InlierTest {
  const std::vector<Eigen::Vector3d>& src;
  const std::vector<Eigen::Vector3d>& dst;
  const std::vector<Eigen::Matrix3d>& cov_src;
  const std::vector<Eigen::Matrix3d>& cov_dst;
  const VerificationOptions& o;
  std::vector<double> trace;  // tr(Σ) per pair (rotation invariant)

  InlierTest(const std::vector<Eigen::Vector3d>& s, const std::vector<Eigen::Vector3d>& d,
             const std::vector<Eigen::Matrix3d>& cs, const std::vector<Eigen::Matrix3d>& cd,
             const VerificationOptions& opt)
      : src(s), dst(d), cov_src(cs), cov_dst(cd), o(opt) {
    const double f2 = o.sigma_floor_m * o.sigma_floor_m;
    trace.resize(src.size());
    for (std::size_t i = 0; i < src.size(); ++i)
      trace[i] = 3 * f2 + (cov_src.empty() ? 0.0 : cov_src[i].trace()) + (cov_dst.empty() ? 0.0 : cov_dst[i].trace());
  }
  bool mahalanobis() const { return o.threshold == VerificationOptions::Threshold::kMahalanobis; }

  /// Weight of a pair in the refit: inverse mean variance.
  double weight(std::size_t i) const { return mahalanobis() ? 3.0 / trace[i] : 1.0; }

  bool inlier(const core::Isometry3& T, std::size_t i) const {
    const Eigen::Vector3d e = dst[i] - T * src[i];
    const double e2 = e.squaredNorm();
    if (!mahalanobis()) return e2 < o.inlier_threshold_m * o.inlier_threshold_m;
    // eᵀΣ⁻¹e ≥ ‖e‖² / λ_max ≥ ‖e‖² / tr Σ: most outliers are rejected without forming Σ.
    if (e2 > o.chi2 * trace[i]) return false;
    Eigen::Matrix3d S = o.sigma_floor_m * o.sigma_floor_m * Eigen::Matrix3d::Identity();
    if (!cov_dst.empty()) S += cov_dst[i];
    if (!cov_src.empty()) S += T.linear() * cov_src[i] * T.linear().transpose();
    return e.dot(S.ldlt().solve(e)) < o.chi2;
  }

  std::vector<std::uint32_t> inliers(const core::Isometry3& T) const {
    std::vector<std::uint32_t> in;
    for (std::size_t i = 0; i < src.size(); ++i)
      if (inlier(T, i)) in.push_back(static_cast<std::uint32_t>(i));
    return in;
  }
};

int required_iterations(double inlier_fraction, int sample, double confidence, int cap) {
  const double w = std::pow(std::clamp(inlier_fraction, 1e-9, 1.0), sample);
  if (w >= 1.0 - 1e-12) return 1;
  const double n = std::log(1.0 - confidence) / std::log(1.0 - w);
  return static_cast<int>(std::min<double>(cap, std::ceil(n)));
}

}  // namespace

std::optional<RansacResult> ransac_rigid(const std::vector<Eigen::Vector3d>& src,
                                         const std::vector<Eigen::Vector3d>& dst,
                                         const std::vector<Eigen::Matrix3d>& cov_src,
                                         const std::vector<Eigen::Matrix3d>& cov_dst,
                                         const VerificationOptions& options) {
  const std::size_t n = src.size();
  if (n < 3 || dst.size() != n) return std::nullopt;
  if ((!cov_src.empty() && cov_src.size() != n) || (!cov_dst.empty() && cov_dst.size() != n)) return std::nullopt;
  const InlierTest test(src, dst, cov_src, cov_dst, options);
  std::mt19937_64 rng(options.seed);
  std::uniform_int_distribution<std::size_t> pick(0, n - 1);
  RansacResult best;
  std::size_t best_count = 0;
  int needed = options.max_iterations;
  int it = 0;
  std::vector<Eigen::Vector3d> s3(3), d3(3);
  for (; it < needed; ++it) {
    std::size_t a = pick(rng), b = pick(rng), c = pick(rng);
    if (a == b || a == c || b == c) continue;
    s3 = {src[a], src[b], src[c]};
    d3 = {dst[a], dst[b], dst[c]};
    // A rigid motion preserves distances: a sample whose side lengths disagree cannot be all inliers.
    bool rigid = true;
    for (int p = 0; p < 3 && rigid; ++p) {
      const int q = (p + 1) % 3;
      const double ls = (s3[p] - s3[q]).norm(), ld = (d3[p] - d3[q]).norm();
      const double tol =
          3.0 * std::sqrt(test.trace[p == 0 ? a : (p == 1 ? b : c)] + test.trace[q == 0 ? a : (q == 1 ? b : c)]) +
          (test.mahalanobis() ? 0.0 : 2.0 * options.inlier_threshold_m);
      rigid = std::abs(ls - ld) <= tol;
    }
    if (!rigid) continue;
    const auto T = fit_rigid(s3, d3);
    if (!T) continue;
    std::size_t count = 0;
    for (std::size_t i = 0; i < n; ++i) count += test.inlier(*T, i) ? 1 : 0;
    if (count > best_count) {
      best_count = count;
      best.T = *T;
      needed = std::max(it + 1, required_iterations(static_cast<double>(count) / static_cast<double>(n), 3,
                                                    options.confidence, options.max_iterations));
    }
  }
  if (best_count < 3) return std::nullopt;
  // Refit on the inliers (weighted by their precision) and re-select, twice: the minimal-sample pose is noisy.
  best.inliers = test.inliers(best.T);
  for (int round = 0; round < 2; ++round) {
    std::vector<Eigen::Vector3d> s, d;
    std::vector<double> w;
    for (std::uint32_t i : best.inliers) {
      s.push_back(src[i]);
      d.push_back(dst[i]);
      w.push_back(test.weight(i));
    }
    const auto T = fit_rigid(s, d, w);
    if (!T) break;
    auto in = test.inliers(*T);
    if (in.size() < best.inliers.size()) break;
    best.T = *T;
    best.inliers = std::move(in);
  }
  best.iterations = it;
  if (best.inliers.size() < 3) return std::nullopt;
  return best;
}

std::optional<RansacResult> ransac_pnp(const std::vector<Eigen::Vector3d>& X_kf,
                                       const std::vector<Eigen::Vector2f>& pixels, const FeatureSet& query,
                                       const VerificationOptions& options) {
  const std::size_t n = X_kf.size();
  if (n < 4 || pixels.size() != n || !(query.fx > 0) || !(query.fy > 0)) return std::nullopt;
  std::vector<cv::Point3d> obj(n);
  std::vector<cv::Point2d> img(n);
  for (std::size_t i = 0; i < n; ++i) {
    obj[i] = cv::Point3d(X_kf[i].x(), X_kf[i].y(), X_kf[i].z());
    img[i] = cv::Point2d(pixels[i].x(), pixels[i].y());
  }
  const cv::Matx33d K(query.fx, 0, query.cx, 0, query.fy, query.cy, 0, 0, 1);
  cv::Mat rvec, tvec;
  std::vector<int> inl;
  // OpenCV's RANSAC draws from cv::theRNG(): seed it for reproducible results and restore it afterwards.
  const cv::RNG saved = cv::theRNG();
  cv::theRNG() = cv::RNG(options.seed);
  bool ok = false;
  try {
    ok =
        cv::solvePnPRansac(obj, img, K, cv::noArray(), rvec, tvec, false, options.max_iterations,
                           static_cast<float>(options.pnp_reprojection_px), options.confidence, inl, cv::SOLVEPNP_EPNP);
    if (ok && inl.size() >= 4) {
      std::vector<cv::Point3d> o2;
      std::vector<cv::Point2d> i2;
      for (int i : inl) {
        o2.push_back(obj[static_cast<std::size_t>(i)]);
        i2.push_back(img[static_cast<std::size_t>(i)]);
      }
      cv::solvePnP(o2, i2, K, cv::noArray(), rvec, tvec, true, cv::SOLVEPNP_ITERATIVE);
    }
  } catch (const cv::Exception&) {
    ok = false;  // degenerate input (e.g. all points identical): a failed verification, not a crash
  }
  cv::theRNG() = saved;
  if (!ok || inl.size() < 4) return std::nullopt;
  cv::Mat R;
  cv::Rodrigues(rvec, R);
  core::Isometry3 T_C_kf = core::Isometry3::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) T_C_kf.linear()(r, c) = R.at<double>(r, c);
    T_C_kf.translation()(r) = tvec.at<double>(r);
  }
  if (!T_C_kf.matrix().allFinite()) return std::nullopt;
  // Re-select inliers under the refined pose (points must also be in front of the camera).
  RansacResult res;
  const double th2 = options.pnp_reprojection_px * options.pnp_reprojection_px;
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d pc = T_C_kf * X_kf[i];
    if (pc.z() <= 1e-6) continue;
    const double du = query.fx * pc.x() / pc.z() + query.cx - pixels[i].x();
    const double dv = query.fy * pc.y() / pc.z() + query.cy - pixels[i].y();
    if (du * du + dv * dv < th2) res.inliers.push_back(static_cast<std::uint32_t>(i));
  }
  // T_kf_query = (T_Bq_C · T_C_kf)⁻¹
  res.T = (query.T_B_C * T_C_kf).inverse();
  res.iterations = options.max_iterations;
  if (res.inliers.size() < 4) return std::nullopt;
  return res;
}

VerificationResult verify_matches(const FeatureSet& query, const FeatureSet& kf,
                                  const std::vector<FeatureMatch>& matches, const VerificationOptions& options) {
  VerificationResult r;
  r.putative = matches.size();
  if (static_cast<int>(matches.size()) < options.min_matches) {
    r.reason = "few_matches";
    return r;
  }
  std::vector<FeatureMatch> pairs3, pairs2;
  for (const auto& m : matches) {
    if (!kf.has_point[m.k]) continue;
    (query.has_point[m.q] ? pairs3 : pairs2).push_back(m);
  }
  using Mode = VerificationOptions::Mode;
  const Mode mode = options.mode != Mode::kAuto ? options.mode
                    : static_cast<int>(pairs3.size()) >= options.min_matches ? Mode::k3d3d
                                                                            : Mode::kPnp;
  const std::string method = core::enum_name(VerificationOptions::kModeNames, mode);
  r.method = method;
  std::vector<FeatureMatch> used;
  std::optional<RansacResult> fit;
  if (method == "3d3d") {
    used = pairs3;
    if (static_cast<int>(used.size()) < options.min_matches) {
      r.reason = "few_point_matches";
      return r;
    }
    std::vector<Eigen::Vector3d> src, dst;
    std::vector<Eigen::Matrix3d> cs, cd;
    for (const auto& m : used) {
      src.push_back(query.points_B[m.q]);
      dst.push_back(kf.points_B[m.k]);
      cs.push_back(query.cov_B[m.q]);
      cd.push_back(kf.cov_B[m.k]);
    }
    fit = ransac_rigid(src, dst, cs, cd, options);
  } else {
    // PnP: every match whose keyframe side has a 3D point, whether or not the query has one.
    used = pairs3;
    used.insert(used.end(), pairs2.begin(), pairs2.end());
    if (static_cast<int>(used.size()) < options.min_matches) {
      r.reason = "few_point_matches";
      return r;
    }
    std::vector<Eigen::Vector3d> X;
    std::vector<Eigen::Vector2f> px;
    for (const auto& m : used) {
      X.push_back(kf.points_B[m.k]);
      px.push_back(query.pixels[m.q]);
    }
    fit = ransac_pnp(X, px, query, options);
  }
  if (!fit) {
    r.reason = "ransac";
    return r;
  }
  for (std::uint32_t i : fit->inliers) r.inliers.push_back(used[i]);
  std::sort(r.inliers.begin(), r.inliers.end(), [](const FeatureMatch& a, const FeatureMatch& b) { return a.q < b.q; });
  r.T_kf_query = fit->T;
  if (static_cast<int>(r.inliers.size()) < options.min_inliers) {
    r.reason = "few_inliers";
    return r;
  }
  if (static_cast<double>(r.inliers.size()) < options.min_inlier_ratio * static_cast<double>(used.size())) {
    r.reason = "low_inlier_ratio";
    return r;
  }
  if (options.planar_check) {
    const Eigen::Vector3d z = fit->T.linear().col(2);
    const double tilt = std::acos(std::clamp(z.z(), -1.0, 1.0));
    if (tilt > options.max_tilt_rad || std::abs(fit->T.translation().z()) > options.max_dz_m) {
      r.reason = "not_planar";
      return r;
    }
  }
  r.ok = true;
  return r;
}

}  // namespace dvslam::place
