#pragma once
/// Geometric verification of a place candidate (ALGORITHMS.md §9): putative descriptor matches between
/// the query frame and a keyframe (direct index + Lowe ratio + one-to-one), then RANSAC over
///  - 3D-3D (stereo): minimal 3-point rigid fit (Kabsch / Umeyama without scale), inliers by the
///    Mahalanobis distance of the residual under the points' stereo covariances (default) or by a fixed
///    distance in metres; or
///  - 2D-3D (monocular query): OpenCV solvePnPRansac of the keyframe's 3D points against the query pixels.
/// Returns the relative pose T_kf_query (maps points of the query robot frame into the keyframe robot
/// frame: p_kf = T_kf_query · p_query) and the inlier correspondences.
///
/// Why a covariance-scaled threshold: stereo depth noise grows with the square of the depth
/// (σ_z = z² σ_d / (f b), §3.2), so a point at 15 m is ~100× less certain than one at 1.5 m; any fixed
/// distance either rejects the far, correct points or accepts near outliers. The residual
/// e = p_kf - (R p_q + t) has covariance Σ = Σ_kf + R Σ_q Rᵀ + σ_floor² I (σ_floor covers unmodelled
/// error and zero covariances); e is an inlier when eᵀ Σ⁻¹ e < χ²₃(0.99) = 11.34. The fixed mode
/// (threshold in metres) remains for data without covariances.
#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "dvslam/core/options.hpp"
#include "dvslam/core/config.hpp"
#include "dvslam/core/rigid_fit.hpp"
#include "dvslam/core/messages.hpp"
#include "dvslam/place/features.hpp"

namespace dvslam::place {

struct VerificationOptions {
  /// kAuto (3D-3D if enough point pairs, else PnP), k3d3d, kPnp (YAML "auto", "3d3d", "pnp").
  enum class Mode { kAuto, k3d3d, kPnp };
  static inline const core::EnumNames<Mode> kModeNames{{"auto", Mode::kAuto}, {"3d3d", Mode::k3d3d}, {"pnp", Mode::kPnp}};
  Mode mode{Mode::kAuto};
  double ratio{0.8};                     ///< Lowe ratio: best / second-best descriptor distance below this
  double max_descriptor_distance{0.6};   ///< L2 distance of unit descriptors above which no match is made
  bool check_laplacian{true};            ///< reject pairs whose Laplacian signs differ (SURF)
  int min_matches{12};                   ///< putative matches needed to try RANSAC
  int min_inliers{12};                   ///< inliers needed to accept
  double min_inlier_ratio{0.25};         ///< inliers / putative matches needed to accept
  enum class Threshold { kMahalanobis, kFixed };  ///< YAML "mahalanobis" or "fixed"
  static inline const core::EnumNames<Threshold> kThresholdNames{{"mahalanobis", Threshold::kMahalanobis},
                                                                 {"fixed", Threshold::kFixed}};
  Threshold threshold{Threshold::kMahalanobis};
  double chi2{11.34};                    ///< χ²₃ gate for the Mahalanobis test (99 %)
  double sigma_floor_m{0.02};            ///< m, isotropic noise added to every residual covariance
  double inlier_threshold_m{0.10};       ///< m, fixed mode
  double pnp_reprojection_px{3.0};       ///< px, PnP inlier threshold
  int max_iterations{300};               ///< RANSAC cap (adaptive stopping below it)
  double confidence{0.999};              ///< RANSAC success probability for adaptive stopping
  std::uint64_t seed{7};                 ///< RANSAC RNG seed (deterministic results)
  bool planar_check{true};               ///< a ground robot's relative pose is planar: reject tilted/lifted fits
  double max_tilt_rad{0.2};              ///< rad, max roll/pitch of T_kf_query
  double max_dz_m{0.5};                  ///< m, max |z| of T_kf_query's translation

  /// Keys as the member names. Throws core::ConfigError.
  template <class V>
  void fields(V& v) {
    v("mode", mode, kModeNames);
    v("ratio", ratio, core::Range{0.0, 1.0, false, true});
    v("max_descriptor_distance", max_descriptor_distance, core::Range{0.0, 2.0, false, true});
    v("check_laplacian", check_laplacian);
    v("min_matches", min_matches, core::Range{3, 1e6});
    v("min_inliers", min_inliers, core::Range{3, 1e6});
    v("min_inlier_ratio", min_inlier_ratio, core::Range{0.0, 1.0});
    v("threshold", threshold, kThresholdNames);
    v("chi2", chi2, core::Range{0.0, 1e3, false, true});
    v("sigma_floor_m", sigma_floor_m, core::Range{0.0, 10.0});
    v.require(threshold != Threshold::kMahalanobis || sigma_floor_m > 0, "sigma_floor_m",
              "must be > 0 with threshold: mahalanobis (zero covariances would give a zero gate)");
    v("inlier_threshold_m", inlier_threshold_m, core::Range{0.0, 100.0, false, true});
    v("pnp_reprojection_px", pnp_reprojection_px, core::Range{0.0, 1e3, false, true});
    v("max_iterations", max_iterations, core::Range{1, 1e6});
    v("confidence", confidence, core::Range{0.0, 1.0, true, true});
    v("seed", seed);
    v("planar_check", planar_check);
    v("max_tilt_rad", max_tilt_rad, core::Range{0.0, 3.2});
    v("max_dz_m", max_dz_m, core::Range{0.0, 1e3});
  }
  void load(core::ConfigNode& n) { core::load_options(n, *this); }
};

/// A putative match: feature `q` of the query set ↔ feature `k` of the keyframe set.
struct FeatureMatch {
  std::uint32_t q{0}, k{0};
  float distance{0};  ///< L2 descriptor distance
};

/// Putative matches by descriptor: for each query feature, the nearest keyframe feature among those that
/// share its direct-index node, accepted by the ratio and distance tests, then made one-to-one (a keyframe
/// feature claimed twice keeps its closest query feature). `query_nodes` holds each query feature's node
/// at the keyframe index's level.
std::vector<FeatureMatch> match_features(const FeatureSet& query, const std::vector<NodeId>& query_nodes,
                                         const FeatureSet& kf, const DirectIndex& kf_index,
                                         const VerificationOptions& options);

/// Rigid transform T minimizing Σ w_i ‖dst_i - T src_i‖² (core/rigid_fit.hpp).
using core::fit_rigid;

struct RansacResult {
  core::Isometry3 T{core::Isometry3::Identity()};  ///< dst ≈ T src
  std::vector<std::uint32_t> inliers;              ///< indices into the input pairs
  int iterations{0};
};

/// RANSAC 3D-3D: dst_i ≈ T src_i. Covariances may be empty (then only σ_floor / the fixed threshold apply).
/// nullopt if fewer than 3 pairs or no hypothesis reaches 3 inliers.
std::optional<RansacResult> ransac_rigid(const std::vector<Eigen::Vector3d>& src,
                                         const std::vector<Eigen::Vector3d>& dst,
                                         const std::vector<Eigen::Matrix3d>& cov_src,
                                         const std::vector<Eigen::Matrix3d>& cov_dst,
                                         const VerificationOptions& options);

/// RANSAC PnP: keyframe points X_kf (robot frame of the keyframe, m) seen at query pixels (rectified, px)
/// by the query camera (fx, fy, cx, cy, T_B_C of `query`). Returns T_kf_query and the inlier indices.
std::optional<RansacResult> ransac_pnp(const std::vector<Eigen::Vector3d>& X_kf,
                                       const std::vector<Eigen::Vector2f>& pixels, const FeatureSet& query,
                                       const VerificationOptions& options);

struct VerificationResult {
  bool ok{false};
  std::string reason;  ///< why not ("few_matches", "ransac", "few_inliers", "not_planar", ...)
  std::string method;  ///< "3d3d" or "pnp"
  core::Isometry3 T_kf_query{core::Isometry3::Identity()};
  std::size_t putative{0};
  std::vector<FeatureMatch> inliers;
};

/// Verify putative matches geometrically (method chosen by options.mode).
VerificationResult verify_matches(const FeatureSet& query, const FeatureSet& kf,
                                  const std::vector<FeatureMatch>& matches, const VerificationOptions& options);

}  // namespace dvslam::place
