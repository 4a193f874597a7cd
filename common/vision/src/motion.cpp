#include "dvslam/vision/motion.hpp"

#include <opencv2/calib3d.hpp>

#include <cmath>
#include <string>

namespace dvslam::vision {

void PnpOptions::load(core::ConfigNode& n) {
  n.get("reprojection_px", reprojection_px, core::Range{0.0, 100.0, true});
  n.get("iterations", iterations, core::Range{1, 1e6});
  n.get("confidence", confidence, core::Range{0.0, 1.0, true, true});
  n.get("min_inliers", min_inliers, core::Range{4, 1e6});
  n.get("refine", refine);
}

core::Result<PnpResult> solve_pnp_ransac(const std::vector<Eigen::Vector3d>& points_ref,
                                         const std::vector<Eigen::Vector2d>& pixels_cur,
                                         const core::PinholeCamera& camera, const PnpOptions& o) {
  if (points_ref.size() != pixels_cur.size())
    return core::make_error("size_mismatch", "PnP: " + std::to_string(points_ref.size()) + " points but " +
                                                 std::to_string(pixels_cur.size()) + " pixels");
  std::vector<cv::Point3d> obj;
  std::vector<cv::Point2d> img;
  std::vector<int> ids;
  for (std::size_t i = 0; i < points_ref.size(); ++i) {
    if (!points_ref[i].allFinite() || !pixels_cur[i].allFinite()) continue;
    obj.emplace_back(points_ref[i].x(), points_ref[i].y(), points_ref[i].z());
    img.emplace_back(pixels_cur[i].x(), pixels_cur[i].y());
    ids.push_back(static_cast<int>(i));
  }
  if (static_cast<int>(obj.size()) < std::max(4, o.min_inliers))
    return core::make_error("too_few_points", "PnP: " + std::to_string(obj.size()) + " valid correspondences, need " +
                                                  std::to_string(std::max(4, o.min_inliers)));
  const cv::Mat K = (cv::Mat_<double>(3, 3) << camera.fx, 0, camera.cx, 0, camera.fy, camera.cy, 0, 0, 1);
  cv::Mat rvec, tvec;
  std::vector<int> inl;
  bool ok = false;
  try {
    ok = cv::solvePnPRansac(obj, img, K, cv::noArray(), rvec, tvec, false, o.iterations,
                            static_cast<float>(o.reprojection_px), o.confidence, inl, cv::SOLVEPNP_EPNP);
  } catch (const cv::Exception& e) {
    return core::make_error("no_consensus", std::string("PnP: OpenCV: ") + e.what());
  }
  if (!ok || static_cast<int>(inl.size()) < o.min_inliers)
    return core::make_error("no_consensus", "PnP: RANSAC found " + std::to_string(inl.size()) + " inliers, need " +
                                                std::to_string(o.min_inliers));
  if (o.refine) {
    std::vector<cv::Point3d> io;
    std::vector<cv::Point2d> ii;
    for (int k : inl) {
      io.push_back(obj[static_cast<std::size_t>(k)]);
      ii.push_back(img[static_cast<std::size_t>(k)]);
    }
    cv::solvePnPRefineLM(io, ii, K, cv::noArray(), rvec, tvec);
    // Re-collect the inliers of the refined pose.
    std::vector<cv::Point2d> proj;
    cv::projectPoints(obj, rvec, tvec, K, cv::noArray(), proj);
    inl.clear();
    for (std::size_t k = 0; k < obj.size(); ++k) {
      const double e = std::hypot(proj[k].x - img[k].x, proj[k].y - img[k].y);
      if (e <= o.reprojection_px) inl.push_back(static_cast<int>(k));
    }
    if (static_cast<int>(inl.size()) < o.min_inliers)
      return core::make_error("no_consensus", "PnP: " + std::to_string(inl.size()) + " inliers after refinement");
  }
  cv::Mat R;
  cv::Rodrigues(rvec, R);
  PnpResult res;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) res.T_cur_ref.linear()(r, c) = R.at<double>(r, c);
    res.T_cur_ref.translation()(r) = tvec.at<double>(r);
  }
  std::vector<cv::Point2d> proj;
  cv::projectPoints(obj, rvec, tvec, K, cv::noArray(), proj);
  double se = 0;
  for (int k : inl) {
    const auto i = static_cast<std::size_t>(k);
    se += std::pow(proj[i].x - img[i].x, 2) + std::pow(proj[i].y - img[i].y, 2);
    res.inliers.push_back(ids[i]);
  }
  res.rms_px = std::sqrt(se / static_cast<double>(std::max<std::size_t>(1, inl.size())));
  return res;
}

}  // namespace dvslam::vision
