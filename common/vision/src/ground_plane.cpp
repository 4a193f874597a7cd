#include "dvslam/vision/ground_plane.hpp"

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>

#include <opencv2/calib3d.hpp>

namespace dvslam::vision {

void GroundPlaneOptions::load(core::ConfigNode& n) {
  n.get("min_below_m", min_below_m, core::Range{0, 100});
  n.get("min_range_m", min_range_m, core::Range{0, 1e4});
  n.get("max_range_m", max_range_m, core::Range{0, 1e4, true});
  n.get("max_lateral_m", max_lateral_m, core::Range{0, 1e4, true});
  n.get("inlier_m", inlier_m, core::Range{0, 10, true});
  n.get("iterations", iterations, core::Range{1, 1e6});
  n.get("min_inliers", min_inliers, core::Range{3, 1e7});
  n.get("max_tilt_rad", max_tilt_rad, core::Range{0, 1.6, true});
  n.get("seed", seed);
  if (min_range_m >= max_range_m) n.fail("min_range_m", "must be below max_range_m");
}

core::Isometry3 body_frame_on_plane(const Eigen::Vector3d& normal_C, double height_m) {
  const Eigen::Vector3d z = normal_C.normalized();
  Eigen::Vector3d x = Eigen::Vector3d::UnitZ() - z * z.z();  // the optical axis, projected
  x.normalize();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d R_C_B;  // columns: B's axes in C
  R_C_B.col(0) = x;
  R_C_B.col(1) = y;
  R_C_B.col(2) = z;
  core::Isometry3 T_B_C = core::Isometry3::Identity();
  T_B_C.linear() = R_C_B.transpose();
  T_B_C.translation() = Eigen::Vector3d(0, 0, height_m);  // the optical centre above B's origin
  return T_B_C;
}

namespace {
/// Plane n·p + d = 0 (n unit) through the points, least squares.
bool fit_plane(const std::vector<Eigen::Vector3d>& pts, Eigen::Vector3d& n, double& d) {
  if (pts.size() < 3) return false;
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const auto& p : pts) c += p;
  c /= static_cast<double>(pts.size());
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  for (const auto& p : pts) A += (p - c) * (p - c).transpose();
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(A, Eigen::ComputeFullU);
  n = svd.matrixU().col(2);
  d = -n.dot(c);
  return n.allFinite();
}
}  // namespace

core::Result<GroundPlane> fit_ground_plane(const std::vector<Eigen::Vector3d>& points_C,
                                           const GroundPlaneOptions& opt) {
  std::vector<Eigen::Vector3d> cand;
  for (const auto& p : points_C)
    if (p.allFinite() && p.y() >= opt.min_below_m && p.z() >= opt.min_range_m && p.z() <= opt.max_range_m &&
        std::abs(p.x()) <= opt.max_lateral_m)
      cand.push_back(p);
  GroundPlane out;
  out.candidates = cand.size();
  if (cand.size() < std::max<std::size_t>(opt.min_inliers, 3))
    return core::make_error("too_few_points", "ground plane: " + std::to_string(cand.size()) +
                                                  " points below the camera, need " + std::to_string(opt.min_inliers));
  const Eigen::Vector3d up(0, -1, 0);
  const double cos_tilt = std::cos(opt.max_tilt_rad);
  std::mt19937_64 rng(opt.seed);
  std::uniform_int_distribution<std::size_t> pick(0, cand.size() - 1);
  std::size_t best = 0;
  Eigen::Vector3d best_n = up;
  double best_d = 0;
  for (int it = 0; it < opt.iterations; ++it) {
    const Eigen::Vector3d& a = cand[pick(rng)];
    const Eigen::Vector3d& b = cand[pick(rng)];
    const Eigen::Vector3d& c = cand[pick(rng)];
    Eigen::Vector3d n = (b - a).cross(c - a);
    if (n.norm() < 1e-9) continue;
    n.normalize();
    if (n.dot(up) < 0) n = -n;
    if (n.dot(up) < cos_tilt) continue;
    const double d = -n.dot(a);
    std::size_t count = 0;
    for (const auto& p : cand) count += std::abs(n.dot(p) + d) <= opt.inlier_m;
    if (count > best) {
      best = count;
      best_n = n;
      best_d = d;
    }
  }
  if (best < opt.min_inliers)
    return core::make_error("no_plane", "ground plane: best plane has " + std::to_string(best) + " inliers of " +
                                            std::to_string(cand.size()) + ", need " + std::to_string(opt.min_inliers));
  // Least squares on the inliers, twice (the refit may gather a few more).
  Eigen::Vector3d n = best_n;
  double d = best_d;
  std::vector<Eigen::Vector3d> in;
  for (int pass = 0; pass < 2; ++pass) {
    in.clear();
    for (const auto& p : cand)
      if (std::abs(n.dot(p) + d) <= opt.inlier_m) in.push_back(p);
    Eigen::Vector3d n2;
    double d2 = 0;
    if (!fit_plane(in, n2, d2)) break;
    if (n2.dot(up) < 0) {
      n2 = -n2;
      d2 = -d2;
    }
    n = n2;
    d = d2;
  }
  double se = 0;
  for (const auto& p : in) se += (n.dot(p) + d) * (n.dot(p) + d);
  out.normal_C = n;
  // The plane n·p + d = 0 with n up: the optical centre (origin) lies d above it when d > 0.
  out.height_m = d;
  out.inliers = in.size();
  out.rms_m = in.empty() ? 0.0 : std::sqrt(se / static_cast<double>(in.size()));
  if (!(out.height_m > 0))
    return core::make_error("no_plane", "ground plane: the camera is not above the fitted plane");
  out.T_B_C = body_frame_on_plane(n, out.height_m);
  return out;
}

core::Result<GroundPlane> estimate_ground_plane(const StereoCalibration& calibration, const cv::Mat& left,
                                                const cv::Mat& right, const GroundPlaneOptions& opt) {
  // Dense semi-global matching (the road is nearly textureless for a keypoint detector): a point
  // every 3 pixels of the lower image, where the road is.
  StereoRectifier rectifier(calibration);
  cv::Mat l, r;
  if (auto st = rectifier.rectify(left, right, l, r); !st) return st.error();
  if (l.type() != CV_8UC1 || r.type() != CV_8UC1)
    return core::make_error("bad_image", "ground plane: 8-bit gray images expected");
  const int block = 5;
  auto sgbm = cv::StereoSGBM::create(0, 128, block, 8 * block * block, 32 * block * block, 1, 0, 10, 100, 2,
                                     cv::StereoSGBM::MODE_SGBM);
  cv::Mat disparity;
  sgbm->compute(l, r, disparity);  // CV_16S, 1/16 px
  const core::StereoRig& rig = rectifier.rig();
  std::vector<Eigen::Vector3d> pts;
  for (int v = static_cast<int>(rig.left.cy); v < disparity.rows; v += 3)
    for (int u = 0; u < disparity.cols; u += 3) {
      const double d = disparity.at<std::int16_t>(v, u) / 16.0;
      if (!(d > 1.0)) continue;
      if (auto p = rig.triangulate(u, v, d)) pts.push_back(*p);
    }
  return fit_ground_plane(pts, opt);
}

core::Result<core::Isometry3> camera_mounting(const StereoCalibration& calibration,
                                              const std::optional<core::Isometry3>& T_C_body, bool use_body,
                                              const cv::Mat& left, const cv::Mat& right,
                                              const GroundPlaneOptions& options, std::string* how) {
  if (use_body && T_C_body) {
    if (how) *how = "calibrated body frame";
    return T_C_body->inverse();
  }
  auto g = estimate_ground_plane(calibration, left, right, options);
  if (!g) return g.error();
  if (how) {
    // Camera pitch (optical axis above the plane, +up) and roll from the plane's normal in C.
    const double pitch = std::asin(std::clamp(g->normal_C.z(), -1.0, 1.0)) * 180.0 / M_PI;
    const double roll = std::atan2(g->normal_C.x(), -g->normal_C.y()) * 180.0 / M_PI;
    char buf[200];
    std::snprintf(buf, sizeof buf,
                  "ground plane (camera %.3f m above it, pitch %.2f deg, roll %.2f deg; %zu of %zu points, rms %.3f m)",
                  g->height_m, pitch, roll, g->inliers, g->candidates, g->rms_m);
    *how = buf;
  }
  return g->T_B_C;
}

}  // namespace dvslam::vision
