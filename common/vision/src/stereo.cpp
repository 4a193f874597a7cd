// Stereo matching and triangulation (ALGORITHMS.md §3.2).
//
// Why the sub-pixel disparity defaults to a patch fit: after rectification the epipolar constraint is
// exact, so the disparity can be measured by correlating the left patch along the right row at the
// left keypoint's own position. Its error is then the 1-D matching error alone, whereas the
// difference of two independently interpolated SURF positions adds both detectors' localisation
// noise — which grows with the sampling step of the octave (2^o px). ZNCC tolerates the gain/offset
// differences between the two cameras; the parabola through the cost at the best integer disparity
// and its neighbours gives the sub-pixel minimum (the same fit the detector uses in scale space).
// Measured (test StereoMatching.PatchRefinement…: a real EuRoC / KITTI frame and its copy shifted by a
// known sub-pixel disparity, independent noise σ = 2 grey levels in each): median |error| 0.05 px and
// 90th percentile 0.15-0.18 px with an 11×11 patch, against 0.08-0.10 / 0.35-0.50 px for the keypoint
// difference; a 7×7 patch is no better than the keypoints, 15×15 slightly better again but more
// exposed to disparity gradients on slanted surfaces, hence radius 5.
#include "dvslam/vision/stereo.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "dvslam/vision/matching.hpp"

namespace dvslam::vision {

void StereoMatchOptions::load(core::ConfigNode& n) {
  n.get("row_band_px", row_band_px, core::Range{0.0, 100.0});
  n.get("min_disparity", min_disparity, core::Range{0.0, 1e4});
  n.get("max_disparity", max_disparity, core::Range{0.0, 1e4, false, true});
  n.get("ratio", ratio, core::Range{0.0, 1.0, false, true});
  n.get("max_distance", max_distance, core::Range{0.0, 2.0, true});
  n.get("max_scale_ratio", max_scale_ratio, core::Range{1.0, 100.0});
  n.get("check_laplacian", check_laplacian);
  n.get("left_right_check", left_right_check);
  std::string sp = subpixel == SubPixel::kPatch ? "patch" : "keypoint";
  n.get("subpixel", sp, {"patch", "keypoint"});
  subpixel = sp == "patch" ? SubPixel::kPatch : SubPixel::kKeypoint;
  n.get("patch_radius", patch_radius, core::Range{1, 15});
  n.get("patch_search", patch_search, core::Range{1, 10});
  n.get("min_zncc", min_zncc, core::Range{-1.0, 1.0});
  n.get("require_refinement", require_refinement);
  if (max_disparity <= min_disparity) n.fail("max_disparity", "must exceed min_disparity");
}

void TriangulationOptions::load(core::ConfigNode& n) {
  n.get("pixel_sigma", pixel_sigma, core::Range{0.0, 100.0, true});
  n.get("min_disparity", min_disparity, core::Range{0.0, 1e4, true});
  n.get("max_range", max_range, core::Range{0.0, 1e6, true});
}

std::optional<double> refine_disparity(const cv::Mat& left, const cv::Mat& right, double u, double v, double d0,
                                       int radius, int search, double min_zncc) {
  if (left.empty() || right.empty() || left.type() != CV_8UC1 || right.type() != CV_8UC1) return std::nullopt;
  const int x = static_cast<int>(std::lround(u)), y = static_cast<int>(std::lround(v));
  const int di0 = static_cast<int>(std::lround(d0));
  const int n = 2 * radius + 1;
  // Candidate right patch centres x − d for d in [di0 − search − 1, di0 + search + 1] (one extra on each
  // side for the parabola's neighbours).
  const int d_lo = di0 - search - 1, d_hi = di0 + search + 1;
  if (y - radius < 0 || y + radius >= left.rows || y + radius >= right.rows) return std::nullopt;
  if (x - radius < 0 || x + radius >= left.cols) return std::nullopt;
  if (x - d_hi - radius < 0 || x - d_lo + radius >= right.cols) return std::nullopt;
  // Left patch statistics.
  double sl = 0, sll = 0;
  for (int r = -radius; r <= radius; ++r) {
    const std::uint8_t* pl = left.ptr<std::uint8_t>(y + r) + x - radius;
    for (int c = 0; c < n; ++c) {
      sl += pl[c];
      sll += static_cast<double>(pl[c]) * pl[c];
    }
  }
  const double N = static_cast<double>(n) * n;
  const double var_l = sll - sl * sl / N;
  if (!(var_l > N * 4.0)) return std::nullopt;  // textureless (σ < 2 grey levels)
  const int nd = d_hi - d_lo + 1;
  std::vector<double> cost(static_cast<std::size_t>(nd), 2.0);
  for (int k = 0; k < nd; ++k) {
    const int d = d_lo + k;
    double sr = 0, srr = 0, slr = 0;
    for (int r = -radius; r <= radius; ++r) {
      const std::uint8_t* pl = left.ptr<std::uint8_t>(y + r) + x - radius;
      const std::uint8_t* pr = right.ptr<std::uint8_t>(y + r) + x - d - radius;
      for (int c = 0; c < n; ++c) {
        sr += pr[c];
        srr += static_cast<double>(pr[c]) * pr[c];
        slr += static_cast<double>(pl[c]) * pr[c];
      }
    }
    const double var_r = srr - sr * sr / N;
    if (var_r <= 1e-9) continue;
    const double rho = (slr - sl * sr / N) / std::sqrt(var_l * var_r);
    cost[static_cast<std::size_t>(k)] = 1.0 - rho;
  }
  // Best integer disparity inside the search range proper (k = 1 … nd − 2).
  int best = -1;
  for (int k = 1; k + 1 < nd; ++k)
    if (best < 0 || cost[static_cast<std::size_t>(k)] < cost[static_cast<std::size_t>(best)]) best = k;
  if (best < 0) return std::nullopt;
  const double c0 = cost[static_cast<std::size_t>(best)];
  if (1.0 - c0 < min_zncc) return std::nullopt;
  const double cm = cost[static_cast<std::size_t>(best - 1)], cp = cost[static_cast<std::size_t>(best + 1)];
  if (cm < c0 || cp < c0) return std::nullopt;  // minimum on the border of the search range
  const double denom = cm - 2.0 * c0 + cp;
  const double delta = denom > 1e-12 ? 0.5 * (cm - cp) / denom : 0.0;
  if (std::fabs(delta) > 1.0) return std::nullopt;
  // The patch is centred on the integer pixel x; the disparity field is locally constant, so the
  // same disparity applies at the sub-pixel keypoint position u.
  return static_cast<double>(d_lo + best) + delta;
}

std::vector<StereoMatch> match_stereo(const FeatureSet& left, const FeatureSet& right, const StereoMatchOptions& o,
                                      const cv::Mat& left_image, const cv::Mat& right_image) {
  std::vector<StereoMatch> out;
  const int nl = static_cast<int>(left.size()), nr = static_cast<int>(right.size());
  if (nl == 0 || nr == 0) return out;
  // Right features sorted by row for the band search.
  std::vector<int> order(static_cast<std::size_t>(nr));
  for (int i = 0; i < nr; ++i) order[static_cast<std::size_t>(i)] = i;
  std::sort(order.begin(), order.end(), [&](int a, int b) {
    return right.keypoints[static_cast<std::size_t>(a)].y < right.keypoints[static_cast<std::size_t>(b)].y;
  });
  std::vector<float> ys(static_cast<std::size_t>(nr));
  for (int i = 0; i < nr; ++i)
    ys[static_cast<std::size_t>(i)] = right.keypoints[static_cast<std::size_t>(order[static_cast<std::size_t>(i)])].y;

  struct Best {
    float d1{std::numeric_limits<float>::infinity()}, d2{std::numeric_limits<float>::infinity()};
    int i1{-1};
    void add(float d, int i) {
      if (d < d1) {
        d2 = d1;
        d1 = d;
        i1 = i;
      } else if (d < d2) {
        d2 = d;
      }
    }
  };
  std::vector<Best> lbest(static_cast<std::size_t>(nl)), rbest(static_cast<std::size_t>(nr));
  const float band = static_cast<float>(o.row_band_px);
  for (int li = 0; li < nl; ++li) {
    const Keypoint& kl = left.keypoints[static_cast<std::size_t>(li)];
    const auto lo = std::lower_bound(ys.begin(), ys.end(), kl.y - band);
    for (auto it = lo; it != ys.end() && *it <= kl.y + band; ++it) {
      const int ri = order[static_cast<std::size_t>(it - ys.begin())];
      const Keypoint& kr = right.keypoints[static_cast<std::size_t>(ri)];
      const double d = kl.x - kr.x;
      if (d < o.min_disparity || d > o.max_disparity) continue;
      if (o.check_laplacian && kl.laplacian != kr.laplacian) continue;
      const double sr = kl.scale > kr.scale ? kl.scale / kr.scale : kr.scale / kl.scale;
      if (sr > o.max_scale_ratio) continue;
      const float dist = descriptor_distance_sq(left.descriptors[static_cast<std::size_t>(li)],
                                                right.descriptors[static_cast<std::size_t>(ri)]);
      lbest[static_cast<std::size_t>(li)].add(dist, ri);
      rbest[static_cast<std::size_t>(ri)].add(dist, li);
    }
  }
  const double r2 = o.ratio * o.ratio, max_d2 = o.max_distance * o.max_distance;
  const bool patch = o.subpixel == StereoMatchOptions::SubPixel::kPatch && !left_image.empty() && !right_image.empty();
  for (int li = 0; li < nl; ++li) {
    const Best& b = lbest[static_cast<std::size_t>(li)];
    if (b.i1 < 0 || b.d1 > max_d2) continue;
    if (std::isfinite(b.d2) && !(b.d1 < r2 * b.d2)) continue;
    if (o.left_right_check && rbest[static_cast<std::size_t>(b.i1)].i1 != li) continue;
    const Keypoint& kl = left.keypoints[static_cast<std::size_t>(li)];
    const Keypoint& kr = right.keypoints[static_cast<std::size_t>(b.i1)];
    StereoMatch m;
    m.left = li;
    m.right = b.i1;
    m.u = kl.x;
    m.v = kl.y;
    m.disparity = kl.x - kr.x;
    m.distance = std::sqrt(b.d1);
    if (patch) {
      if (auto d = refine_disparity(left_image, right_image, kl.x, kl.y, m.disparity, o.patch_radius, o.patch_search,
                                    o.min_zncc)) {
        // Keep the fit of the patch at the integer pixel, shifted to the sub-pixel keypoint column:
        // the right-image position is then u − d.
        m.disparity = *d;
        m.refined = true;
      } else if (o.require_refinement) {
        continue;
      }
    }
    if (m.disparity < o.min_disparity || m.disparity > o.max_disparity) continue;
    out.push_back(m);
  }
  return out;
}

Eigen::Matrix3d triangulation_jacobian(const core::StereoRig& rig, double u, double v, double d) {
  const double b = rig.baseline, fx = rig.left.fx, fy = rig.left.fy;
  const double X = (u - rig.left.cx) * b / d, Y = (v - rig.left.cy) * (fx / fy) * b / d, Z = fx * b / d;
  Eigen::Matrix3d J;
  J << b / d, 0, -X / d,             //
      0, (fx / fy) * b / d, -Y / d,  //
      0, 0, -Z / d;
  return J;
}

Eigen::Matrix3d stereo_input_covariance(double s) {
  Eigen::Matrix3d S;
  S << 1, 0, 1,  //
      0, 1, 0,   //
      1, 0, 2;
  return s * s * S;
}

std::optional<StereoPoint> triangulate_stereo(const core::StereoRig& rig, double u, double v, double d,
                                              const TriangulationOptions& o) {
  if (!std::isfinite(u) || !std::isfinite(v) || !std::isfinite(d)) return std::nullopt;
  if (d < o.min_disparity || !(d > 0)) return std::nullopt;
  const auto p = rig.triangulate(u, v, d);
  if (!p || p->z() > o.max_range) return std::nullopt;
  StereoPoint sp;
  sp.p_C = *p;
  const Eigen::Matrix3d J = triangulation_jacobian(rig, u, v, d);
  sp.cov_C = J * stereo_input_covariance(o.pixel_sigma) * J.transpose();
  const Eigen::Matrix3d R_BC = rig.T_B_C.linear();
  sp.p_B = rig.T_B_C * sp.p_C;
  sp.cov_B = R_BC * sp.cov_C * R_BC.transpose();
  return sp;
}

}  // namespace dvslam::vision
