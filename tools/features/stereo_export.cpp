// dvslam-features stereo: one pair through the front-end → points.ply, matches.png, summary.json.
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <nlohmann/json.hpp>

#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>

#include "dvslam/core/stats.hpp"
#include "dvslam/datasets/stereo_calibration.hpp"
#include "dvslam/vision/frontend.hpp"
#include "tool.hpp"

namespace dvslam::tools::features {
namespace fs = std::filesystem;

int run_stereo(const StereoArgs& a) {
  auto calib = datasets::load_stereo_calibration(a.calib, a.width, a.height);
  if (!calib) {
    std::cerr << "dvslam-features stereo: " << calib.error().detail << "\n";
    return 1;
  }
  vision::StereoFrontendOptions opts;
  if (!a.config.empty()) opts = vision::StereoFrontendOptions::from_file(a.config);
  vision::StereoFrontend fe(opts, *calib);
  const cv::Mat L = cv::imread(a.left, cv::IMREAD_GRAYSCALE), R = cv::imread(a.right, cv::IMREAD_GRAYSCALE);
  if (L.empty() || R.empty()) {
    std::cerr << "dvslam-features stereo: cannot read " << (L.empty() ? a.left : a.right) << "\n";
    return 1;
  }
  auto frame = fe.process(L, R, 0);
  if (!frame) {
    std::cerr << "dvslam-features stereo: " << frame.error().kind << ": " << frame.error().detail << "\n";
    return 1;
  }
  fs::create_directories(a.out_dir);
  const auto& rig = fe.rig();
  const core::Isometry3 T_C_B = rig.T_B_C.inverse();
  const cv::Mat& Lr = fe.last_left_rectified();

  // points.ply (ASCII): position, grey level of the left pixel, disparity and depth σ.
  std::vector<const core::Feature*> pts;
  for (const auto& f : frame->features)
    if (f.has_point) pts.push_back(&f);
  {
    std::ofstream o(a.out_dir + "/points.ply");
    o << "ply\nformat ascii 1.0\ncomment dvslam-features stereo: "
      << (a.frame == "camera" ? "rectified left camera frame (m)" : "robot frame (m)") << "\nelement vertex "
      << pts.size()
      << "\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\nproperty uchar green\nproperty "
         "uchar blue\n"
         "property float disparity\nproperty float sigma_depth\nend_header\n";
    o << std::setprecision(6);
    for (const auto* f : pts) {
      const Eigen::Vector3d p = a.frame == "camera" ? Eigen::Vector3d(T_C_B * f->point_B) : f->point_B;
      const Eigen::Matrix3d cov_C = T_C_B.linear() * f->cov_B * T_C_B.linear().transpose();
      const int g = Lr.at<std::uint8_t>(std::clamp(static_cast<int>(std::lround(f->v)), 0, Lr.rows - 1),
                                        std::clamp(static_cast<int>(std::lround(f->u)), 0, Lr.cols - 1));
      o << p.x() << " " << p.y() << " " << p.z() << " " << g << " " << g << " " << g << " " << f->disparity << " "
        << std::sqrt(cov_C(2, 2)) << "\n";
    }
    if (!o) throw std::runtime_error("cannot write " + a.out_dir + "/points.ply");
  }
  // matches.png: the rectified left image above the right one, each stereo match a line coloured by
  // disparity (blue near 0, red at the largest).
  {
    cv::Mat both, colour;
    cv::vconcat(fe.last_left_rectified(), fe.last_right_rectified(), both);
    cv::cvtColor(both, colour, cv::COLOR_GRAY2BGR);
    double dmax = 1;
    for (const auto& m : fe.last_matches()) dmax = std::max(dmax, m.disparity);
    cv::Mat lut(1, 256, CV_8UC1);
    for (int i = 0; i < 256; ++i) lut.at<std::uint8_t>(0, i) = static_cast<std::uint8_t>(i);
    cv::Mat cmap;
    cv::applyColorMap(lut, cmap, cv::COLORMAP_JET);
    const int H = fe.last_left_rectified().rows;
    for (const auto& m : fe.last_matches()) {
      const auto c = cmap.at<cv::Vec3b>(0, std::clamp(static_cast<int>(255 * m.disparity / dmax), 0, 255));
      const cv::Scalar col(c[0], c[1], c[2]);
      const cv::Point2f pl(static_cast<float>(m.u), static_cast<float>(m.v));
      const cv::Point2f pr(static_cast<float>(m.u - m.disparity), static_cast<float>(m.v + H));
      cv::circle(colour, pl, 3, col, 1, cv::LINE_AA);
      cv::circle(colour, pr, 3, col, 1, cv::LINE_AA);
      cv::line(colour, pl, pr, col, 1, cv::LINE_AA);
    }
    if (!cv::imwrite(a.out_dir + "/matches.png", colour))
      throw std::runtime_error("cannot write " + a.out_dir + "/matches.png");
  }
  std::vector<double> depth;
  for (const auto* f : pts) depth.push_back((T_C_B * f->point_B).z());
  nlohmann::json s;
  s["left"] = a.left;
  s["right"] = a.right;
  s["calibration"] = calib->source;
  s["rectified_input"] = calib->rectified;
  s["width"] = L.cols;
  s["height"] = L.rows;
  s["fx"] = rig.left.fx;
  s["baseline_m"] = rig.baseline;
  s["left_features"] = fe.last_left().size();
  s["right_features"] = fe.last_right().size();
  s["stereo_matches"] = fe.last_matches().size();
  s["points"] = pts.size();
  s["median_depth_m"] = depth.empty() ? 0.0 : core::median(depth);
  s["frame"] = a.frame;
  const auto& t = fe.last_timings();
  s["ms"] = {{"rectify", t.rectify_ms},
             {"extract", t.extract_ms},
             {"stereo", t.stereo_ms},
             {"tracking", t.tracking_ms},
             {"total", t.total_ms}};
  std::ofstream(a.out_dir + "/summary.json") << s.dump(2) << "\n";
  std::cerr << "[features] " << pts.size() << " points from " << fe.last_matches().size() << " stereo matches → "
            << a.out_dir << "/{points.ply,matches.png,summary.json}\n";
  return 0;
}

}  // namespace dvslam::tools::features
